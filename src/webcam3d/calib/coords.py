"""Scaled image coordinates of the calibration (single view and two views).

Per camera: distortion centre c = image centre (COLMAP pixel convention), scale
s = max(width, height) / 2, distorted scaled coordinates q = (p - c) / s [N x 2], undistorted
homogeneous (q, 1 + lam |q|^2) (division model, lam dimensionless). In pixels lam / s^2 = k_pix
(per squared pixel); with a focal f the COLMAP SIMPLE_DIVISION parameter is k = lam (f / s)^2.
"""

from __future__ import annotations

import numpy as np

Array = np.ndarray


def centre_scale(width: int, height: int) -> tuple[Array, float]:
    """Distortion centre (image centre, COLMAP pixel convention) and scale s (px)."""
    return np.array([width / 2.0, height / 2.0]), max(width, height) / 2.0


def corner_r2(width: int, height: int) -> float:
    """Squared radius of the image corner in scaled coordinates."""
    _c, s = centre_scale(width, height)
    return float(np.sum((np.array([width, height]) / 2 / s) ** 2))


def lam_lower_bound(lam_min: float, r2max: float) -> float:
    """Smallest lam allowed: lam_min, and 1 + lam r^2 > 0.1 up to the squared radius r2max."""
    return max(lam_min, -0.9 / r2max)


def lift(q: Array, lam: float | Array) -> Array:
    """q [..., N x 2] -> homogeneous undistorted (q, 1 + lam |q|^2) [..., N x 3].
    lam must broadcast against q[..., 0]."""
    r2 = np.sum(q**2, axis=-1)
    w = 1.0 + np.asarray(lam) * r2
    q = np.broadcast_to(q, w.shape + (2,))
    return np.concatenate([q, w[..., None]], axis=-1)


def distortion_disagreement(lam_1: float, lam_2: float, width: int, height: int) -> float:
    """Pixels between where two division models (scaled coordinates, centre = image centre,
    s = long side / 2) put the undistorted image corner."""
    _c, s = centre_scale(width, height)
    r = float(np.hypot(width, height)) / 2.0 / s
    return float(abs(r / (1.0 + lam_1 * r * r) - r / (1.0 + lam_2 * r * r)) * s)
