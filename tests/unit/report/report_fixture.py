"""A results/{ds}/ directory with every stage's files (recon_fixture's scene), for report tests."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from recon_fixture import make_recon_dir, scene
from webcam3d.io import camera_record, write_json, write_table
from webcam3d.schemas import MATCHES, MATCHING_SUMMARY, OBJECTS


def make_dataset_dir(root: Path, ds: str = "demo", stages: tuple[str, ...] = ("calib", "matches", "sync", "recon")) -> tuple[Path, Path]:
    """(results/{ds} directory, ground-truth directory)."""
    d = root / "results" / ds
    cams, X, colours, traj = scene()
    rng = np.random.default_rng(1)
    gt = root / "gt"
    write_json({c.name: camera_record(c, fps, t0) for c, fps, t0 in zip(cams, (25.0, 15.0), (0.0, 1.25))}, gt / "cameras.json")
    write_table(traj.assign(kind="car", t=traj.t)[["object_id", "kind", "t", "x", "y", "z"]], gt / "objects.parquet", OBJECTS)
    infos = {}
    for c, fps in zip(cams, (25.0, 15.0)):
        i = c.intrinsics
        bg = np.full((i.height, i.width, 3), 200, np.uint8)
        for x in range(0, i.width, 40):
            cv2.line(bg, (x, 0), (x, i.height), (60, 60, 60), 2)
        uv, _ = c.project(X)
        for (u, v), col in zip(uv, colours):
            cv2.circle(bg, (int(u), int(v)), 5, tuple(int(k) for k in col), -1)
        (d / "cams" / c.name).mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(d / "cams" / c.name / "background.png"), bg)
        infos[c.name] = {"width": i.width, "height": i.height, "fps": fps, "frames": 250, "duration": 250 / fps}
        write_json(infos[c.name] | {"camera": c.name}, d / "cams" / c.name / "camera.json")
        if "calib" in stages:
            write_json({"status": "ok", "reason": "", "f": i.f * 1.05, "k": i.k * 0.9}
                       if c.name == "cam0" else {"status": "failed", "reason": "no lines found", "f": None, "k": None},
                       d / "cams" / c.name / "calib_single.json")
    write_json({"dataset": ds, "twin": None, "cameras": ["cam0", "cam1"], "pairs": ["cam0__cam1"], "reference": "cam0",
                "resolution": {k: [v["width"], v["height"]] for k, v in infos.items()},
                "fps": {k: v["fps"] for k, v in infos.items()}, "frames": {k: v["frames"] for k, v in infos.items()},
                "duration": {k: v["duration"] for k, v in infos.items()}, "ground_truth": str(gt), "control_points": None},
               d / "dataset.json")
    p = d / "pairs" / "cam0__cam1"
    p.mkdir(parents=True, exist_ok=True)
    if "matches" in stages:
        ua, _ = cams[0].project(X)
        ub, _ = cams[1].project(X)
        write_table(pd.DataFrame({"xa": ua[:, 0], "ya": ua[:, 1], "xb": ub[:, 0], "yb": ub[:, 1],
                                  "score": rng.uniform(0.5, 1, len(X))}), p / "verified_sift_magsac.parquet", MATCHES)
        write_table(pd.DataFrame({"pair": ["cam0__cam1"] * 2, "matcher": ["sift", "learned"], "estimator": ["magsac"] * 2,
                                  "tentative": [120, 80], "verified": [60, 0], "status": ["ok", "failed"],
                                  "confidence": [0.97, 0.0], "reason": ["", "too few inliers"]}),
                    d / "matching.parquet", MATCHING_SUMMARY)
    if "sync" in stages:
        beta = np.linspace(-5, 5, 101)
        write_json({"status": "ok", "reason": "", "alpha_b": 1 / 15, "beta_b": 1.3, "score": 0.82,
                    "score_curve": {"offset_s": beta.tolist(), "score": np.exp(-((beta - 1.3) ** 2)).tolist()}}, p / "sync.json")
    if "recon" in stages:
        make_recon_dir(d / "reconstruction")
    return d, gt
