"""Match tables against the ground-truth cameras: how many matches agree with the true
epipolar geometry."""

from __future__ import annotations

import numpy as np
import pandas as pd

from webcam3d.camera import fundamental_from_cameras
from webcam3d.geometry import sampson_distance
from webcam3d.io import camera_from_record


def gt_match_errors(gt: dict[str, dict], pair: str, df: pd.DataFrame | None) -> tuple[float | None, float | None]:
    """(median Sampson error in px, % of matches under 2 px) of a match table (xa, ya, xb, yb:
    distorted pixels) against the ground-truth cameras gt ({camera: cameras.json record}):
    undistort with the true intrinsics, Sampson distance to the true F. (None, None) without
    matches or ground truth for both cameras of the pair."""
    a, b = pair.split("__")
    if df is None or not len(df) or a not in gt or b not in gt:
        return None, None
    try:
        ca, _, _ = camera_from_record(a, gt[a])
        cb, _, _ = camera_from_record(b, gt[b])
    except Exception:  # noqa: BLE001 - other models: no GT column
        return None, None
    xa = ca.intrinsics.undistort_pixels(df[["xa", "ya"]].to_numpy(float))
    xb = cb.intrinsics.undistort_pixels(df[["xb", "yb"]].to_numpy(float))
    e = sampson_distance(fundamental_from_cameras(ca, cb), xa, xb)
    return float(np.median(e)), float(np.mean(e < 2.0) * 100)
