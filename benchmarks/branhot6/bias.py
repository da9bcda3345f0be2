"""branhot6 diagnosis experiment (issue 7; docs/benchmarks/reconstruction_branhot6.txt), kept as run. Ground truth for diagnosis only.
Run from the repo root: PYTHONPATH=src python benchmarks/branhot6/bias.py ARGS (see the doc for the arguments used)."""
import numpy as np, yaml, pandas as pd
from pathlib import Path
from webcam3d import io
from webcam3d.recon import main as rm
from webcam3d.recon.inputs import load_problem
ds=Path('/work/main/results/branhot'); tw=Path('/work/main/results/twins/branhot')
conf=yaml.safe_load(open('config/config.yaml'))['reconstruction']
meta={c: io.read_json(ds/'cams'/c/'camera.json') for c in ['cam0','cam1']}
problem,_=load_problem(ds,meta,'single','ransac',conf['matchers'])
gt=rm.read_ground_truth(tw/'ground_truth'); objs=gt['objects']
dyn=problem.dynamic
print(objs.groupby('kind').object_id.nunique())
groups={o:g.sort_values('t') for o,g in objs.groupby('object_id')}
for c,name in enumerate(problem.names):
    cam,fps,t0=gt['cameras'][name]
    m=np.flatnonzero(dyn.cam==c)
    t=t0+dyn.frame[m]/fps
    best=np.full(len(m),np.inf); off=np.zeros((len(m),2)); who=np.full(len(m),-1)
    for o,g in groups.items():
        X=np.stack([np.interp(t,g.t,g[k],left=np.nan,right=np.nan) for k in 'xyz'],1)
        ok=np.isfinite(X).all(1)
        if not ok.any(): continue
        uv,_=cam.project(np.nan_to_num(X))
        d=np.linalg.norm(uv-dyn.uv[m],axis=1); d[~ok]=np.inf
        better=d<best; best[better]=d[better]; off[better]=(dyn.uv[m]-uv)[better]; who[better]=o
    print(name,'nearest true projection: median %.2f px, p90 %.2f'%(np.median(best),np.percentile(best,90)))
    oid=dyn.object_id[m]
    for o in np.unique(oid)[:30]:
        k=oid==o
        print('  obj %3d gt %3d n %5d |d| med %.2f  mean offset (%.2f, %.2f) px'%(o,np.bincount(who[k]+1).argmax()-1,k.sum(),np.median(best[k]),*off[k].mean(0)))
