"""Centroid vs box centre of the pixels a twin's objects change (issue 3, session 8): for
unoccluded objects (visible_fraction > 0.95) in every 10th of the first 600 frames, the pixels
inside the ground-truth visible box that differ from the twin's true background by more than
3 / 10 / 20 grey levels; prints the median offset of their centroid and of their extent's
middle from the box centre, and the fraction of the box they fill.

    PYTHONPATH=src .venv/bin/python benchmarks/experiments/tracking_contrast_centroid.py croatia cam0
"""
import sys

import numpy as np
import pandas as pd

from webcam3d import io

ds, cam = sys.argv[1], sys.argv[2]
twin = f"results/twins/{ds}"
vis = pd.read_parquet(f"{twin}/ground_truth/visibility.parquet")
vis = vis[(vis.camera == cam) & (vis.visible_fraction > 0.95)]
by_frame = dict(tuple(vis.groupby("frame")))
bg = io.read_image(f"{twin}/background_{cam}.png", gray=True).astype(np.int16)
rows = []
for f, img in io.iter_frames(f"{twin}/{cam}.mp4", set(range(0, 600, 10)), gray=True):
    d = np.abs(img.astype(np.int16) - bg)
    for o in by_frame.get(f, vis.iloc[:0]).itertuples():
        x0, y0, x1, y1 = int(o.x0), int(o.y0), int(o.x1), int(o.y1)  # x1, y1: pixel edges
        sub = d[y0:y1, x0:x1]
        for thr in (3, 10, 20):
            ys, xs = np.nonzero(sub > thr)
            if len(ys) < 5:
                continue
            # pixel centres at index + 0.5; the box centre at (x0 + x1) / 2
            rows.append((thr, xs.mean() + 0.5 - (x1 - x0) / 2, ys.mean() + 0.5 - (y1 - y0) / 2,
                         (ys.max() + 1 + ys.min()) / 2 - (y1 - y0) / 2, len(ys) / sub.size))
r = pd.DataFrame(rows, columns=["thr", "dx_centroid", "dy_centroid", "dy_extent", "fill"])
print(ds, cam, r.groupby("thr").median().round(2).to_string())
