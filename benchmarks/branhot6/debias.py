"""branhot6 diagnosis experiment (issue 7; docs/benchmarks/reconstruction_branhot6.txt), kept as run. Ground truth for diagnosis only.
Run from the repo root: PYTHONPATH=src python benchmarks/branhot6/debias.py ARGS (see the doc for the arguments used)."""
import sys, time, json, numpy as np, yaml
from dataclasses import replace
from pathlib import Path
sys.path.insert(0, 'benchmarks')
from recon_truth_cost import with_structure
from webcam3d import io
from webcam3d.recon import main as rm, sfm
from webcam3d.recon.ba import residuals
from webcam3d.recon.problem import Problem, DynamicObs, State
from webcam3d.recon.inputs import load_problem
twin, variant, modes = sys.argv[1], sys.argv[2], sys.argv[3].split(',')
ds=Path('/work/main/results')/twin; tw=Path('/work/main/results/twins')/twin
conf=yaml.safe_load(open('config/config.yaml'))['reconstruction']
conf.update(json.loads(sys.argv[4]) if len(sys.argv)>4 else {})
init,est,setting=rm.parse_variant(variant)
cams=sorted(p.name for p in (ds/'cams').iterdir())
meta={c: io.read_json(ds/'cams'/c/'camera.json') for c in cams}
problem,_=load_problem(ds,meta,init,est,conf['matchers'])
gt=rm.read_ground_truth(tw/'ground_truth'); cp=io.read_control_points(tw/'control_points.csv')
dyn=problem.dynamic
def run(p, tag):
    opts=replace(rm.options_from_conf(conf,setting,est), static_check=False)
    res,m=rm.run_variant(p,opts,cp,gt); g=m.get('ground_truth') or {}
    print(f"{twin} {variant} {tag}: {m['status']} rot {g.get('rotation_error_deg',np.nan):.2f} tdir {g.get('translation_direction_error_deg',np.nan):.2f} focal {g.get('focal_error_pct',np.nan):.1f} % e_cp {(m.get('e_cp') or {}).get('all',{}).get('mean',np.nan):.2f} e_traj {(m.get('e_traj') or {}).get('all',{}).get('median',np.nan):.2f} 3D {g.get('trajectory_3d_error_pct',np.nan):.2f} % ({m['cpu_seconds']:.0f} s CPU) {m['reason'][:200]}", flush=True)
for mode in modes:
    uv=dyn.uv.copy()
    if mode=='oracle':
        objs=gt['objects']; groups={o:g.sort_values('t') for o,g in objs.groupby('object_id')}
        for c,name in enumerate(problem.names):
            cam,fps,t0=gt['cameras'][name]; m=np.flatnonzero(dyn.cam==c); t=t0+dyn.frame[m]/fps
            best=np.full(len(m),np.inf); off=np.zeros((len(m),2))
            for o,g in groups.items():
                X=np.stack([np.interp(t,g.t,g[k],left=np.nan,right=np.nan) for k in 'xyz'],1); ok=np.isfinite(X).all(1)
                if not ok.any(): continue
                pr,_=cam.project(np.nan_to_num(X)); d=np.linalg.norm(pr-dyn.uv[m],axis=1); d[~ok]=np.inf
                b=d<best; best[b]=d[b]; off[b]=(dyn.uv[m]-pr)[b]
            uv[m]-=off  # every observation moved onto the true projection's offset-free position: per-observation oracle
        tag='oracle tracks (per observation)'
    elif mode=='raw':
        tag='raw tracks '+(sys.argv[4] if len(sys.argv)>4 else '')
    elif mode=='so':
        so=sfm.reconstruct(problem, replace(rm.options_from_conf(conf,'SO',est), plane_prior=False, static_check=False))
        S=so.state
        S2=State(poses=dict(S.poses), intr={k:v.copy() for k,v in S.intr.items()}, sync={c:(cc.alpha,cc.beta) for c,cc in enumerate(problem.cams)},
                 static_inlier=np.ones(len(problem.static),bool), dynamic_inlier=np.ones(len(dyn),bool))
        S2=with_structure(problem,S2,rm.options_from_conf(conf,setting,est),(0,1,1.0))
        _,ed=residuals(problem,S2)
        from webcam3d.recon import factors as F
        for c in S2.poses:
            m=np.flatnonzero((dyn.cam==c)&np.isfinite(ed))
            ed_vec=np.zeros((len(m),2))
            for s,sp in S2.splines.items(): pass
            # residual vectors
            from webcam3d.recon.ba import spline_assignment
            sid,tt=spline_assignment(problem,S2)
            vec=np.full((len(dyn),2),np.nan)
            for s,sp in S2.splines.items():
                k=np.flatnonzero((dyn.cam==c)&(sid==s))
                if len(k): vec[k]=dyn.uv[k]-F.project(S2.poses[c].R,S2.poses[c].t,S2.intr[c],sp.evaluate(tt[k]))
            ok=np.isfinite(vec).all(1)&(dyn.cam==c)
            med=np.median(vec[ok],axis=0); print('  cam',c,'median residual at SO cameras',med.round(3), 'n',ok.sum())
            uv[dyn.cam==c]-=med
        tag='tracks debiased at the SO cameras'
    p=Problem(problem.cams,problem.ref,problem.static,DynamicObs(dyn.object_id,dyn.cam,dyn.frame,uv))
    run(p, tag)
