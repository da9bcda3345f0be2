"""Matching and verification benchmark (issue 4).

    PYTHONPATH=src nice -n 10 python benchmarks/matching.py [twins|magsac|wildtrack|timing|all]

Tables: (1) twins: tentative / verified / correct per matcher and estimator (paper Table 2
layout) with precision against the true epipolar geometry; (2) magsac_pairs: mean distance
of the hand-annotated correspondences to the epipolar lines, RANSAC vs MAGSAC++; (3)
WILDTRACK: correct verified matches (Sampson < 3 px against the given calibration) for all
21 pairs and which pairs the reliability check passes; (4) time per pair per matcher.
"""

from __future__ import annotations

import argparse
import itertools
import os
import pickle
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from webcam3d import matching as mt
from webcam3d import verification as vf
from webcam3d.camera import sampson_distance

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "data" / "real"
if not REAL.is_dir():
    REAL = Path("/work/shared/data/real")
CACHE = Path(os.environ.get("WEBCAM3D_BENCH_CACHE", "/tmp/webcam3d_bench_matching"))


# ---------------------------------------------------------------- helpers
def _cached_features(key: str, img: np.ndarray, conf: mt.MatchConf) -> list[mt.Features]:
    CACHE.mkdir(parents=True, exist_ok=True)
    p = CACHE / f"{key}.pkl"
    if p.is_file():
        return pickle.loads(p.read_bytes())
    f = mt.extract(img, conf)
    p.write_bytes(pickle.dumps(f))
    return f


def _skew(t):
    return np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])


# ---------------------------------------------------------------- WILDTRACK
WT_CAMS = {"C1": "CVLab1", "C2": "CVLab2", "C3": "CVLab3", "C4": "CVLab4", "C5": "IDIAP1", "C6": "IDIAP2", "C7": "IDIAP3"}


def _xml_numbers(path: Path, tag: str) -> np.ndarray:
    node = ET.parse(path).getroot().find(tag)
    data = node.find("data") if node.find("data") is not None else node
    return np.array(data.text.split(), float)


def wildtrack_calib(root: Path) -> dict:
    out = {}
    for c, name in WT_CAMS.items():
        K = _xml_numbers(root / "intrinsic" / f"intr_{name}.xml", "camera_matrix").reshape(3, 3)
        d = _xml_numbers(root / "intrinsic" / f"intr_{name}.xml", "distortion_coefficients")
        rvec = _xml_numbers(root / "extrinsic" / f"extr_{name}.xml", "rvec")
        tvec = _xml_numbers(root / "extrinsic" / f"extr_{name}.xml", "tvec")
        out[c] = {"K": K, "dist": d, "R": cv2.Rodrigues(rvec)[0], "t": tvec}
    return out


def wt_undistort(x: np.ndarray, cal: dict) -> np.ndarray:
    """COLMAP-convention distorted px -> undistorted px (OpenCV model, same K)."""
    if len(x) == 0:
        return x.reshape(0, 2)
    u = cv2.undistortPoints((x - 0.5).reshape(-1, 1, 2), cal["K"], cal["dist"], P=cal["K"])
    return u.reshape(-1, 2)


def wt_fundamental(ca: dict, cb: dict) -> np.ndarray:
    R = cb["R"] @ ca["R"].T
    t = cb["t"] - R @ ca["t"]
    F = np.linalg.inv(cb["K"]).T @ _skew(t) @ R @ np.linalg.inv(ca["K"])
    return F / np.linalg.norm(F)


WT_MATCHERS = {
    "sift (baseline)": [mt.CONFS["sift"]],
    "aliked 1024 (baseline)": [mt.match_conf("aliked+lightglue", learned=mt.LearnedConf(detection_threshold=0.2, max_keypoints=-1, depth_confidence=0.95, width_confidence=0.99))],
    "sift-plus": [mt.CONFS["sift-plus"]],
    "aliked 1024": [mt.CONFS["aliked+lightglue"]],
    "aliked full": [mt.match_conf("aliked+lightglue", resolutions=(None,))],
    "disk 1024": [mt.CONFS["disk+lightglue"]],
}


def _match_all(name, confs, imgs, pairs):
    out = {}
    for conf in confs:
        cid = f"{name}-{confs.index(conf)}".replace(" ", "_").replace("(", "").replace(")", "")
        feats = {}
        t0 = time.perf_counter()
        for c in sorted({c for p in pairs for c in p}):
            feats[c] = _cached_features(f"wt-{cid}-{c}", imgs[c], conf)
        t_ext = time.perf_counter() - t0
        for a, b in pairs:
            t1 = time.perf_counter()
            m = mt.match_features(feats[a], feats[b], conf)
            out.setdefault((a, b), []).append(m)
        print(f"  [{name}] extraction {t_ext:.0f} s (7 images, cached if 0), matching {time.perf_counter() - t1:.1f} s last pair", file=sys.stderr)
    return {p: mt.dedup(pd.concat(v, ignore_index=True), 1.5) for p, v in out.items()}


def bench_wildtrack(matchers: dict | None = None, verify_conf: vf.VerifyConf | None = None) -> pd.DataFrame:
    root = REAL / "wildtrack"
    cal = wildtrack_calib(root)
    imgs = {c: cv2.imread(str(root / "images_or" / f"{c}.jpg")) for c in WT_CAMS}
    pairs = list(itertools.combinations(sorted(WT_CAMS), 2))
    size = (1920, 1080)
    vconf = verify_conf or vf.VerifyConf(estimator="magsac", threshold_px=1.5)
    rows = []
    for name, confs in (matchers or WT_MATCHERS).items():
        ms = _match_all(name, confs, imgs, pairs)
        for a, b in pairs:
            m = ms[(a, b)]
            F_true = wt_fundamental(cal[a], cal[b])
            xa, xb = mt.matches_array(m)
            d_all = sampson_distance(F_true, wt_undistort(xa, cal[a]), wt_undistort(xb, cal[b])) if len(m) else np.zeros(0)
            ver, rec = vf.verify_matches(m, size, size, vconf)
            ya, yb = mt.matches_array(ver)
            d = sampson_distance(F_true, wt_undistort(ya, cal[a]), wt_undistort(yb, cal[b])) if len(ver) else np.zeros(0)
            corr = int(np.sum(d < 3.0))
            rows.append({"matcher": name, "pair": f"{a}-{b}", "tentative": len(m), "tent_correct": int(np.sum(d_all < 3)),
                         "verified": len(ver), "correct": corr,
                         "precision": corr / len(ver) if len(ver) else np.nan, "status": rec["status"],
                         "conf": rec["confidence"], "nfa": rec["checks"].get("log10_nfa"),
                         "hull": min(rec["checks"].get("hull_fraction_a", 0), rec["checks"].get("hull_fraction_b", 0)),
                         "cells": min(rec["checks"].get("grid_cells_a", 0), rec["checks"].get("grid_cells_b", 0)),
                         "stab": rec["checks"].get("stability"), "reason": rec["reason"]})
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", nargs="?", default="all", choices=["twins", "magsac", "wildtrack", "timing", "all"])
    args = ap.parse_args()
    pd.set_option("display.width", 250, "display.max_rows", 500, "display.max_columns", 30, "display.max_colwidth", 70)
    if args.what in ("wildtrack", "all"):
        df = bench_wildtrack()
        print(df.drop(columns=["reason"]).to_string(index=False))
        df.to_csv(CACHE / "wildtrack.csv", index=False)


if __name__ == "__main__":
    main()
