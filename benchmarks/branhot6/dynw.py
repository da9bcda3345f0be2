"""branhot6 diagnosis experiment (issue 7; docs/benchmarks/reconstruction_branhot6.txt), kept as run. Ground truth for diagnosis only.
Run from the repo root: PYTHONPATH=src python benchmarks/branhot6/dynw.py ARGS (see the doc for the arguments used)."""
import sys, time, numpy as np, yaml
from dataclasses import replace
from pathlib import Path
from webcam3d import io
from webcam3d.recon import main as rm, sfm, evaluate as ev
from webcam3d.recon.batch import Batch
from webcam3d.recon.factors import Robust
from webcam3d.recon.inputs import load_problem
twin, variant = sys.argv[1], sys.argv[2]
Ks = [float(k) for k in sys.argv[3].split(',')]
ds=Path('/work/main/results')/twin; tw=Path('/work/main/results/twins')/twin
conf=yaml.safe_load(open('config/config.yaml'))['reconstruction']
init,est,setting=rm.parse_variant(variant)
cams=sorted(p.name for p in (ds/'cams').iterdir())
meta={c: io.read_json(ds/'cams'/c/'camera.json') for c in cams}
problem,_=load_problem(ds,meta,init,est,conf['matchers'])
gt=rm.read_ground_truth(tw/'ground_truth'); cp=io.read_control_points(tw/'control_points.csv')
orig=Batch._spline
K=[1.0]
def patched(self, values, jac):
    r=self.rob; self.rob=Robust(r.sigma_px*K[0], r.loss, r.scale)
    try: orig(self, values, jac)
    finally: self.rob=r
Batch._spline=patched
for k in Ks:
    K[0]=k
    t0=time.process_time()
    opts=rm.options_from_conf(conf,setting,est)
    res,m=rm.run_variant(problem,opts,cp,gt)
    g=m.get('ground_truth') or {}
    print(f"{twin} {variant} dyn sigma x{k:g}: {m['status']} rot {g.get('rotation_error_deg',np.nan):.2f} tdir {g.get('translation_direction_error_deg',np.nan):.2f} focal {g.get('focal_error_pct',np.nan):.1f} % e_cp {(m.get('e_cp') or {}).get('all',{}).get('mean',np.nan):.2f} e_traj {(m.get('e_traj') or {}).get('all',{}).get('median',np.nan):.2f} 3D {g.get('trajectory_3d_error_pct',np.nan):.2f} % ({time.process_time()-t0:.0f} s CPU) {m['reason'][:250]}", flush=True)
