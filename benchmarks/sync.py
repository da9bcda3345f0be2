"""Benchmark of webcam3d.sync: twins (ground truth) and the real drone datasets.

    PYTHONPATH=src nice -n 10 python benchmarks/sync.py [--twins] [--drone 1 2 3] [--pairs all|ref]

Drone: tracks are the hand labels (webcam3d.io.read_supplied_tracks, frames as in the files),
undistorted with the OpenCV calibration of each camera; fps from the calibration files; no
offsets are given (search range from the config default). Errors in frames of each camera
against the dataset3 README tables (reference cam0), mean and max over that camera's
detections. Twins: see --help.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from webcam3d.io import read_supplied_tracks
from webcam3d.sync import SyncConf, solve_cameras, sync_pair

REPO = Path(__file__).resolve().parents[1]
SHARED = next((p / "shared" for p in REPO.parents if (p / "shared" / "data" / "real").is_dir()), REPO.parent / "shared")
DRONE = SHARED / "data" / "real" / "drone"
CALIB_FILE = {"mate10": "mate10_1", "sonyG": "sonyG_1"}  # dataset3 fps agree with the tables for these

# dataset3 README tables, reference row cam0: frame_k = alpha * frame_0 + beta
D3_ALPHA = [1.0000, 0.5005, 0.4960, 0.4171, 0.5000, 0.8341]
D3_BETA = [0.00, 1013.95, 546.98, 251.16, 961.02, 137.51]


def drone_camera(ds: Path, k: int, model: str):
    js = json.loads((DRONE / "calibration" / model / f"{CALIB_FILE.get(model, model)}.json").read_text())
    K = np.array(js["K-matrix"], float)
    dist = np.array(js["distCoeff"], float)

    def undistort(uv, K=K, dist=dist):
        return cv2.undistortPoints(uv.reshape(-1, 1, 2).astype(np.float64), K, dist, P=K).reshape(-1, 2)

    tracks = read_supplied_tracks(ds / "detections" / f"cam{k}.txt")
    return tracks, float(js["fps"]), undistort


def run_drone(n: int, conf: SyncConf, pair_mode: str) -> None:
    ds = DRONE / f"dataset{n}"
    models = [ln.split("-")[1].strip() for ln in (ds / "cameras.txt").read_text().splitlines() if ln.strip()]
    cams = [f"cam{k}" for k in range(len(models))]
    data = {c: drone_camera(ds, k, m) for k, (c, m) in enumerate(zip(cams, models))}
    pairs = [(a, b) for i, a in enumerate(cams) for b in cams[i + 1:]]
    if pair_mode == "ref":
        pairs = [p for p in pairs if p[0] == cams[0]]
    results = {}
    print(f"\n## drone dataset{n}: {len(cams)} cameras ({', '.join(models)}), {len(pairs)} pairs, no offsets given")
    print("| pair | status | a | b (frames) | sigma b | model | peak ratio | inliers | time s | reason |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for a, b in pairs:
        ta, fa, ua = data[a]
        tb, fb, ub = data[b]
        t = time.perf_counter()
        r = sync_pair(ta, tb, fa, fb, conf, None, ua, ub, names=(a, b))
        dt = time.perf_counter() - t
        results[(a, b)] = r
        print(f"| {a}__{b} | {r['status']} | {r.get('a', float('nan')):.6f} | {r.get('b', float('nan')):.2f} | "
              f"{r.get('sigma_b', float('nan')):.3f} | {r.get('model', '')} | {r.get('peak_ratio', float('nan')):.2f} | "
              f"{r.get('n_inliers', 0)} | {dt:.1f} | {r.get('reason', '')} |")
    fps = {c: data[c][1] for c in cams}
    glob = solve_cameras(cams, fps, results)
    print(f"\njoint solve: status {glob['status']}, pairs used {len(glob['pairs_used'])}, rejected {glob['pairs_rejected']}")
    if glob["cycle_residuals"]:
        cr = np.array([abs(c["offset_residual_frames"]) for c in glob["cycle_residuals"]])
        print(f"cycle residuals (|offset|, frames of the third camera): median {np.median(cr):.2f}, max {cr.max():.2f}"
              f" over {len(cr)} triangles")
    if n != 3:
        print("(no ground-truth synchronisation for this dataset: pairwise and cycle consistency only)")
        return
    print("\n| camera | fps | est a | est b | gt a | gt b | mean err (frames) | max err (frames) | note |")
    print("|---|---|---|---|---|---|---|---|---|")
    g0 = glob["cameras"][cams[0]]
    for k, c in enumerate(cams[1:], start=1):
        g = glob["cameras"][c]
        if g["status"] != "ok":
            print(f"| {c} | {fps[c]:.3f} | - | - | {D3_ALPHA[k]} | {D3_BETA[k]} | - | - | {g['reason']} |")
            continue
        a_est = g0["alpha"] / g["alpha"]
        b_est = (g0["beta"] - g["beta"]) / g["alpha"]
        j = data[c][0].frame.to_numpy(float)
        f0 = (j - D3_BETA[k]) / D3_ALPHA[k]
        f0_range = data[cams[0]][0].frame
        m = (f0 >= 1) & (f0 <= f0_range.max())
        err = np.abs(a_est * f0[m] + b_est - j[m])
        note = "Mate7: labels drift against the 30 fps timebase (data README)" if models[k] == "mate7" else ""
        print(f"| {c} | {fps[c]:.3f} | {a_est:.5f} | {b_est:.2f} | {D3_ALPHA[k]} | {D3_BETA[k]} | {err.mean():.2f} | "
              f"{err.max():.2f} | {note} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--drone", type=int, nargs="*", default=[])
    ap.add_argument("--twins", nargs="*", default=None)
    ap.add_argument("--pairs", default="all", choices=["all", "ref"])
    ap.add_argument("-v", action="store_true")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO if args.v else logging.WARNING, stream=sys.stderr)
    conf = SyncConf()
    print(f"sync benchmark; conf: search ±{conf.search_range_s} s, coarse {conf.coarse_step_s} s, fine {conf.fine_step_s} s")
    for n in args.drone:
        run_drone(n, conf, args.pairs)
    if args.twins is not None:
        run_twins(args.twins, conf)


def run_twins(names, conf):  # filled below
    raise SystemExit("twins: not yet")


if __name__ == "__main__":
    main()
