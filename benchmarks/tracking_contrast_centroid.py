"""Centroid vs box centre of the pixels a twin's objects change (issue 3, session 8): for
unoccluded objects (visible_fraction > 0.95) in every 10th of the first 600 frames, the pixels
inside the ground-truth visible box that differ from the twin's true background by more than
3 / 10 / 20 grey levels; prints the median offset of their centroid and of their extent's
middle from the box centre, and the fraction of the box they fill.

    PYTHONPATH=src .venv/bin/python benchmarks/tracking_contrast_centroid.py croatia cam0
"""
import sys
import numpy as np, cv2, pandas as pd
ds, cam = sys.argv[1], sys.argv[2]
v = pd.read_parquet(f"results/twins/{ds}/ground_truth/visibility.parquet"); v = v[v.camera == cam]
bg = cv2.cvtColor(cv2.imread(f"results/twins/{ds}/background_{cam}.png"), cv2.COLOR_BGR2GRAY).astype(np.int16)
cap = cv2.VideoCapture(f"results/twins/{ds}/{cam}.mp4")
rows = []
for f in range(0, 600):
    ok, img = cap.read()
    if not ok: break
    if f % 10: continue
    g = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY).astype(np.int16)
    d = np.abs(g - bg)
    for o in v[(v.frame == f) & (v.visible_fraction > 0.95)].itertuples():
        x0, y0, x1, y1 = int(o.x0), int(o.y0), int(o.x1), int(o.y1)
        sub = d[y0:y1, x0:x1]
        for thr in (3, 10, 20):
            ys, xs = np.nonzero(sub > thr)
            if len(ys) < 5: continue
            rows.append((thr, xs.mean() + 0.5 + x0 - (x0 + x1) / 2, ys.mean() + 0.5 + y0 - (y0 + y1) / 2,
                         (ys.max() + 1 + ys.min()) / 2 + y0 - (y0 + y1) / 2, len(ys) / sub.size))
r = pd.DataFrame(rows, columns=["thr", "dx_centroid", "dy_centroid", "dy_extent", "fill"])
print(ds, cam, r.groupby("thr").median().round(2).to_string())
