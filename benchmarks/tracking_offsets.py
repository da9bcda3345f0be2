"""Where a tracker's centre error lies: signed offsets of track points from the ground-truth box
centre, per twin camera (issue 3, session 8: ships' error along the hull and a downward bias).

    PYTHONPATH=src .venv/bin/python benchmarks/tracking_offsets.py lauwhav aalshav croatia

Reads the main job's results/<twin>/cams/<cam>/tracks.parquet and the twin's visibility table;
per frame, track points are matched one-to-one (Hungarian) to visible objects within the
evaluation's radius (max(5, half the box diagonal), as webcam3d.evaluation.tracking). Prints the
median |error|, signed dx, dy, |dx|, |dy|, the GT and track box sizes, and the error split by
visible_fraction > 0.95 (unoccluded) or not.
"""
import sys
import numpy as np, pandas as pd
from scipy.optimize import linear_sum_assignment
for ds in sys.argv[1:]:
    v = pd.read_parquet(f"results/twins/{ds}/ground_truth/visibility.parquet")
    for cam in ("cam0", "cam1"):
        t = pd.read_parquet(f"results/{ds}/cams/{cam}/tracks.parquet")
        g = v[(v.camera == cam) & (v.visible_fraction > 0)].copy()
        g["cx"], g["cy"] = (g.x0 + g.x1) / 2, (g.y0 + g.y1) / 2  # x1, y1: pixel edges (max index + 1)
        g["w"], g["h"] = g.x1 - g.x0, g.y1 - g.y0
        g["r"] = np.maximum(5, 0.5 * np.hypot(g.w, g.h))
        rows = []
        tg = t.groupby("frame"); gg = g.groupby("frame")
        for f, gf in gg:
            if f not in tg.groups: continue
            tf = tg.get_group(f)
            d = np.hypot(gf.cx.values[:, None] - tf.x.values[None], gf.cy.values[:, None] - tf.y.values[None])
            c = np.where(d <= gf.r.values[:, None], d, 1e6)
            i, j = linear_sum_assignment(c)
            ok = c[i, j] < 1e6
            for a, b in zip(i[ok], j[ok]):
                rows.append((tf.x.values[b] - gf.cx.values[a], tf.y.values[b] - gf.cy.values[a], gf.w.values[a], gf.h.values[a], gf.visible_fraction.values[a], tf.w.values[b], tf.h.values[b]))
        r = pd.DataFrame(rows, columns=["dx", "dy", "gw", "gh", "vis", "tw", "th"])
        e = np.hypot(r.dx, r.dy)
        full = r.vis > 0.95
        print(f"{ds} {cam}: n {len(r)} median |e| {e.median():.2f}  median dx {r.dx.median():+.2f} dy {r.dy.median():+.2f}  |dx| {r.dx.abs().median():.2f} |dy| {r.dy.abs().median():.2f}"
              f"  GT box {r.gw.median():.0f}x{r.gh.median():.0f} track box {r.tw.median():.0f}x{r.th.median():.0f}  unoccluded: |e| {e[full].median():.2f} (n {full.sum()}), occluded: {e[~full].median():.2f}")
