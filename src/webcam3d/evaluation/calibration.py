"""Calibration results against the ground-truth intrinsics: focal length error and the ray
angle error of the estimated distortion."""

from __future__ import annotations

import numpy as np

from webcam3d.camera import Intrinsics, ray_angle_error_deg


def focal_error_pct(f: float | None, f_gt: float | None) -> float | None:
    """|f - f_gt| / f_gt in %; None without an estimate or a true focal length."""
    return abs(f - f_gt) / f_gt * 100 if f is not None and f_gt else None


def calibration_errors(g: Intrinsics, single: dict, two: dict) -> dict[str, float]:
    """The ground-truth columns of one camera's calibration row: f_gt, k_gt and, for the
    single-view record `single` and the two-view side `two` (keys params, k_pix), the focal
    error (%) of params[0] and the ray angle error (deg) of the distortion alone (the true
    focal and principal point with the estimated k_pix); NaN where there is no estimate."""
    row = {"f_gt": g.f, "k_gt": g.k}
    for tag, params, k_pix in (("single", single.get("params"), single.get("k_pix")), ("two", two.get("params"), two.get("k_pix"))):
        f_est = params[0] if params else np.nan
        row[f"f_err_{tag}_pct"] = 100 * abs(f_est - g.f) / g.f if np.isfinite(f_est) else np.nan
        kp = float(k_pix) if k_pix is not None else float("nan")
        row[f"ray_dist_{tag}_deg"] = (ray_angle_error_deg(Intrinsics(g.width, g.height, g.f, g.cx, g.cy, kp * g.f**2), g)
                                      if np.isfinite(kp) else np.nan)
    return row
