"""Why objects are not recalled: for each twin camera, the evaluated objects (visible >= 2 s)
that the tracks cover in < 50 % of their visible frames, and how often their box touches
another object's box in view (gap <= 2 px: one foreground blob for a background subtractor)
(issue 3, session 10: the ships' recall).

    PYTHONPATH=src .venv/bin/python benchmarks/experiments/tracking_recall_misses.py aalshav lauwhav ...

Reads the main job's results/<twin>/cams/<cam>/tracks.parquet and the twin's visibility table,
matches them exactly as the tracking benchmark does (webcam3d.evaluation.tracking.match_frames and
visible_hits, box reference, EvalConf defaults) and prints per camera: the objects not recalled, how many of
them touch another object in >= 90 % of their visible frames and of their missed frames, the
recalled objects that do, the share of touching frames among missed and matched frames, and
whether motion could tell the touching objects apart: in the missed frames that touch, the
smallest difference between the object's image velocity and a touching neighbour's (px/frame,
projected reference points differenced over +-5 frames), against the object's own speed.
"""
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from webcam3d.evaluation.tracking import EvalConf, match_frames, visible_hits

TOUCH_PX = 2.0
HALF_WINDOW = 5  # frames each side of the velocity difference
conf = EvalConf()
for ds in sys.argv[1:]:
    vis_all = pd.read_parquet(f"results/twins/{ds}/ground_truth/visibility.parquet")
    cams = json.loads(Path(f"results/twins/{ds}/ground_truth/cameras.json").read_text())
    for cam in sorted(cams):
        vis = vis_all[vis_all.camera == cam].sort_values(["object_id", "frame"])
        by_obj = vis.groupby("object_id")
        vis = vis.assign(**{f"v{c}": (by_obj[c].shift(-HALF_WINDOW) - by_obj[c].shift(HALF_WINDOW)) / (2 * HALF_WINDOW)
                            for c in ("x", "y")})
        m = match_frames(pd.read_parquet(f"results/{ds}/cams/{cam}/tracks.parquet"), vis, conf)
        v = visible_hits(m, vis, cams[cam]["fps"], conf)
        in_view = vis[vis.visible_fraction > 0]
        boxes = {f: g[["object_id", "x0", "y0", "x1", "y1", "vx", "vy"]].to_numpy() for f, g in in_view.groupby("frame")}
        touch, dv = [], []
        for r in v[["frame", "object_id", "x0", "y0", "x1", "y1", "vx", "vy"]].itertuples(index=False):
            o = boxes[r.frame]
            o = o[o[:, 0] != r.object_id]
            gx = np.maximum(o[:, 1] - r.x1, r.x0 - o[:, 3])
            gy = np.maximum(o[:, 2] - r.y1, r.y0 - o[:, 4])
            near = (gx <= TOUCH_PX) & (gy <= TOUCH_PX)
            touch.append(bool(near.any()))
            d = np.hypot(o[near, 5] - r.vx, o[near, 6] - r.vy)
            dv.append(np.nanmin(d) if np.isfinite(d).any() else np.nan)
        v["touch"], v["dv"], v["speed"] = touch, dv, np.hypot(v.vx, v.vy)
        s = v.groupby("object_id").agg(cover=("hit", "mean"), touch=("touch", "mean"))
        s["miss_touch"] = v[~v.hit].groupby("object_id").touch.mean()
        missed = s[s.cover < conf.covered_fraction]
        apart = v[~v.hit & v.touch & v.object_id.isin(missed.index)]
        print(f"{ds} {cam}: {len(missed)} of {len(s)} objects not recalled; of them touching another object in "
              f">= 90 % of their visible frames {int((missed.touch >= 0.9).sum())}, of their missed frames "
              f"{int((missed.miss_touch >= 0.9).sum())}; recalled ones touching in >= 90 % "
              f"{int((s[s.cover >= conf.covered_fraction].touch >= 0.9).sum())}; share of frames touching: "
              f"missed {v[~v.hit].touch.mean():.2f}, matched {v[v.hit].touch.mean():.2f}; in the missed objects' missed "
              f"frames that touch, velocity difference to the closest-moving touching neighbour median "
              f"{apart.dv.median():.2f} px/frame (90th percentile {apart.dv.quantile(0.9):.2f}), own speed median "
              f"{apart.speed.median():.2f}")
