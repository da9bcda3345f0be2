"""Robust estimation of the two-view geometry: the options of a verification, the fundamental
matrix (RANSAC or MAGSAC++) and the dominant homography (MAGSAC++)."""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import cv2
import numpy as np

log = logging.getLogger(__name__)
Array = np.ndarray

ESTIMATORS = {"ransac": cv2.FM_RANSAC, "magsac": cv2.USAC_MAGSAC}


@dataclass(frozen=True, kw_only=True)
class ReliabilityConf:
    min_inliers: int = 15
    max_log10_nfa: float = -2.0  # expected false alarms <= 0.01
    min_hull_fraction: float = 0.02  # convex hull of the inliers / image area, each image
    grid: int = 8
    min_grid_cells: int = 4  # occupied cells of the grid x grid partition, each image
    min_inlier_ratio: float = 0.25  # inliers / tentatives, unless ...
    min_inliers_any_ratio: int = 150  # ... at least this many inliers
    n_bootstrap: int = 50
    bootstrap_fraction: float = 0.7
    min_stability: float = 0.6  # mean Jaccard of bootstrap inlier sets with the full one
    max_bootstrap_sampson_px: float = 2.0  # inliers' median Sampson to bootstrap F (median over F's)
    max_bootstrap_epipole_deg: float = 25.0  # epipole direction change under resampling (median) ...
    min_inliers_unstable_f: int = 50  # ... flags F "unstable"; with fewer inliers: unreliable
    max_homography_fraction: float = 0.9  # F inliers on one homography: F flagged degenerate
    min_confirm_frequency: float = 0.5  # inliers accepted by fewer of the resampled F's are dropped
    stable_frequency: float = 0.8  # parallax inliers accepted by fewer resampled F's are "contested" ...
    max_contested_parallax: float = 0.5  # ... and this share of them (or more: most) makes the pair unreliable
    min_parallax_inliers: int = 5  # ... when there are at least this many parallax inliers


@dataclass(frozen=True, kw_only=True)
class VerifyConf:
    """estimator: "ransac" (cv2.FM_RANSAC) or "magsac" (cv2.USAC_MAGSAC, MAGSAC++).
    threshold_px: inlier threshold (RANSAC) / maximum sigma bound (MAGSAC++) in pixels of the
    original images; confidence, max_iters: stopping criteria; seed: OpenCV RNG seed."""

    estimator: str = "magsac"
    threshold_px: float = 1.5
    confidence: float = 0.9999
    max_iters: int = 10000
    min_tentatives: int = 15
    seed: int = 0
    reliability: ReliabilityConf = field(default_factory=ReliabilityConf)

    def __post_init__(self) -> None:
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"VerifyConf.estimator must be one of {sorted(ESTIMATORS)}, got {self.estimator!r}")
        if self.threshold_px <= 0:
            raise ValueError(f"VerifyConf.threshold_px must be > 0, got {self.threshold_px}")


def estimate_fundamental(xa: Array, xb: Array, conf: VerifyConf) -> tuple[Array | None, Array]:
    """Robust F (x_b^T F x_a = 0) from point arrays [N x 2]; returns (F or None, mask [N] bool)."""
    n = len(xa)
    if n < 8:
        return None, np.zeros(n, bool)
    cv2.setRNGSeed(conf.seed)
    try:
        F, mask = cv2.findFundamentalMat(np.ascontiguousarray(xa, np.float64), np.ascontiguousarray(xb, np.float64),
                                         ESTIMATORS[conf.estimator], conf.threshold_px, conf.confidence,
                                         conf.max_iters)
    except cv2.error as exc:  # degenerate input (e.g. all points identical)
        log.debug("findFundamentalMat failed: %s", exc)
        return None, np.zeros(n, bool)
    if F is None or F.shape != (3, 3) or mask is None:
        return None, np.zeros(n, bool)
    return F / np.linalg.norm(F), mask.ravel().astype(bool)


def homography_support(xa: Array, xb: Array, threshold_px: float, seed: int = 0, max_iters: int = 10000,
                       confidence: float = 0.9999) -> tuple[Array | None, Array]:
    """The dominant homography of correspondences xa, xb [N x 2] (x_b ~ H x_a) by seeded
    MAGSAC++: (H [3 x 3] or None, inlier mask [N] at `threshold_px` transfer error (px, in image b))."""
    n = len(xa)
    if n < 4:
        return None, np.zeros(n, bool)
    cv2.setRNGSeed(seed)
    try:
        H, mask = cv2.findHomography(np.ascontiguousarray(xa, np.float64), np.ascontiguousarray(xb, np.float64),
                                     cv2.USAC_MAGSAC, threshold_px, maxIters=max_iters, confidence=confidence)
    except cv2.error as exc:
        log.debug("findHomography failed: %s", exc)
        return None, np.zeros(n, bool)
    if H is None or mask is None:
        return None, np.zeros(n, bool)
    return H / H[2, 2] if abs(H[2, 2]) > 1e-12 else H, mask.ravel().astype(bool)
