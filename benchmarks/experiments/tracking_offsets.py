"""Where a tracker's centre error lies: signed offsets of track points from the ground-truth box
centre, per twin camera (issue 3, session 8: ships' error along the hull and a downward bias).

    PYTHONPATH=src .venv/bin/python benchmarks/experiments/tracking_offsets.py lauwhav aalshav croatia

Reads the main job's results/<twin>/cams/<cam>/tracks.parquet and the twin's visibility table,
matches them exactly as the tracking benchmark does (webcam3d.evaluation.tracking.match_frames,
box reference) and prints, over the matched measured points (score > 0, as median_error_px): the median |error|, signed dx, dy, |dx|,
|dy|, the GT and track box sizes, and the error split by visible_fraction > 0.95 (unoccluded).
"""
import sys

import numpy as np
import pandas as pd

from webcam3d.evaluation.tracking import match_frames, reference_centres

for ds in sys.argv[1:]:
    vis = pd.read_parquet(f"results/twins/{ds}/ground_truth/visibility.parquet")
    for cam in ("cam0", "cam1"):
        t = pd.read_parquet(f"results/{ds}/cams/{cam}/tracks.parquet")
        g = vis[vis.camera == cam]
        m = match_frames(t, g)
        # matched, measured points (bridged ones, score 0, are not in median_error_px either);
        # match_frames keeps the tracks' index
        m = m[(m.object_id >= 0) & (m.score > 0)].join(t[["w", "h"]])
        g = g.set_index(["frame", "object_id"]).loc[pd.MultiIndex.from_arrays([m.frame, m.object_id])]
        c = reference_centres(g)
        dx, dy = m.x.to_numpy() - c[:, 0], m.y.to_numpy() - c[:, 1]
        e = np.hypot(dx, dy)
        full = g.visible_fraction.to_numpy() > 0.95
        md = np.median
        print(f"{ds} {cam}: n {len(m)} median |e| {md(e):.2f}  median dx {md(dx):+.2f} dy {md(dy):+.2f}"
              f"  |dx| {md(np.abs(dx)):.2f} |dy| {md(np.abs(dy)):.2f}"
              f"  GT box {md(g.x1 - g.x0):.0f}x{md(g.y1 - g.y0):.0f} track box {md(m.w):.0f}x{md(m.h):.0f}"
              f"  unoccluded: |e| {md(e[full]) if full.any() else float('nan'):.2f} (n {full.sum()}),"
              f" occluded: {md(e[~full]) if (~full).any() else float('nan'):.2f}")
