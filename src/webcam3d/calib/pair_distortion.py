"""Division parameters of a pair from other evidence than F: a homography between the
undistorted images (planar or distant scenes), or each camera's line-based (single-view)
estimate when the pair's matches accept it. Scaled coordinates, see webcam3d.calib.coords."""

from __future__ import annotations

import cv2
import numpy as np
from scipy.optimize import least_squares

from webcam3d.calib.options import TwoViewConf
from webcam3d.calib.refine import refine, robust_cost, robust_covariance
from webcam3d.calib.robust import valid_lam
from webcam3d.geometry import distort_normalized, undistort_normalized

Array = np.ndarray


def homography_inliers(qa: Array, qb: Array, lam_a: float, lam_b: float, sa: float, sb: float, thr_px: float, seed: int = 0) -> Array:
    """Mask [N] of the correspondences (scaled distorted coordinates) that one homography
    between the undistorted images explains within thr_px (MAGSAC++)."""
    if len(qa) < 8:
        return np.zeros(len(qa), bool)
    ua = undistort_normalized(qa, lam_a) * sa
    ub = undistort_normalized(qb, lam_b) * sb
    cv2.setRNGSeed(seed)
    _H, mask = cv2.findHomography(ua, ub, cv2.USAC_MAGSAC, thr_px, maxIters=5000, confidence=0.999)
    return np.zeros(len(qa), bool) if mask is None else mask.ravel().astype(bool)


def homography_fraction(qa: Array, qb: Array, lam_a: float, lam_b: float, sa: float, sb: float, thr_px: float, seed: int = 0) -> float:
    """Fraction of the correspondences (scaled distorted coordinates) that one homography
    between the undistorted images explains within thr_px (MAGSAC++). Near 1: a dominant
    plane or a distant scene, where F (and so the focal lengths) is poorly determined."""
    if len(qa) < 8:
        return float("nan")
    return float(homography_inliers(qa, qb, lam_a, lam_b, sa, sb, thr_px, seed).mean())


def _transfer_residuals(x: Array, qa: Array, qb: Array, sa: float, sb: float) -> Array:
    """Symmetric transfer residuals (px, distorted images) of H = x[:8] (H33 = 1) with
    lam_a = x[8], lam_b = x[9]; non-finite ones become 1e3."""
    H = np.append(x[:8], 1.0).reshape(3, 3)
    pa = undistort_normalized(qa, x[8])
    pb = undistort_normalized(qb, x[9])
    hb = np.column_stack([pa, np.ones(len(pa))]) @ H.T
    ha = np.column_stack([pb, np.ones(len(pb))]) @ np.linalg.inv(H).T
    rb = (distort_normalized(hb[:, :2] / hb[:, 2:], x[9]) - qb) * sb
    ra = (distort_normalized(ha[:, :2] / ha[:, 2:], x[8]) - qa) * sa
    r = np.concatenate([rb.ravel(), ra.ravel()])
    return np.where(np.isfinite(r), r, 1e3)


def refine_homography_distortion(qa: Array, qb: Array, lam_a: float, lam_b: float, sa: float, sb: float, thr: float,
                                 lam_bounds: tuple[float, float]) -> dict:
    """Both division parameters from a homography between the undistorted images (scaled
    distorted coordinates qa, qb [N x 2] of correspondences on one plane or a distant scene):
    robust (soft-L1, px) symmetric transfer error in the *distorted* images over H (8) and
    lam_a, lam_b. A point-to-point model: where one homography explains the matches it pins
    the distortions much better than the point-to-line epipolar error, whose F is then
    ill-conditioned. The distortion centres stay at the image centres (free, they trade off
    with H). Returns dict(lam_a, lam_b, lam_std [2], rms_px, H, cost (robust))."""
    ua = undistort_normalized(qa, lam_a)
    ub = undistort_normalized(qb, lam_b)
    H0, _ = cv2.findHomography(ua, ub, 0)
    if H0 is None:
        return {"lam_a": lam_a, "lam_b": lam_b, "lam_std": [np.inf, np.inf], "rms_px": np.inf, "H": None, "cost": np.inf}
    H0 = H0 / H0[2, 2]
    lo, hi = lam_bounds

    def fun(x):
        return _transfer_residuals(x, qa, qb, sa, sb)

    x0 = np.concatenate([H0.ravel()[:8], [np.clip(lam_a, lo, hi), np.clip(lam_b, lo, hi)]])
    bounds = ([-np.inf] * 8 + [lo, lo], [np.inf] * 8 + [hi, hi])
    res = least_squares(fun, x0, loss="soft_l1", f_scale=thr, method="trf", x_scale="jac", max_nfev=300, bounds=bounds)
    r = res.fun.reshape(2, -1, 2)
    cov = robust_covariance(res.jac, res.fun)
    return {"lam_a": float(res.x[8]), "lam_b": float(res.x[9]), "lam_std": np.sqrt(np.maximum(np.diag(cov)[8:10], 0)).tolist(),
            "rms_px": float(np.sqrt(np.mean(np.sum(r**2, -1)))), "H": np.append(res.x[:8], 1.0).reshape(3, 3), "cost": float(res.cost)}


def adopt_line_distortion(F: Array, lam_a: float, lam_b: float, qa: Array, qb: Array, sa: float, sb: float, thr: float,
                          lines: dict, max_increase: float, r2max: tuple[float, float], conf: TwoViewConf) -> dict:
    """Which line-based distortions (lines = {"a": lam or None, "b": ...}, scaled coordinates)
    the pair's inliers qa, qb accept: holding them (F refitted, both lam held) must raise the
    robust Sampson cost by less than max_increase relative to the pair's own lam_a, lam_b.
    Each camera is tried alone, then both together when both pass. Returns dict(adopted (list of
    "a"/"b"), lam_a, lam_b, F, cost_pair, costs (per trial, relative increase))."""
    base = refine(F, lam_a, lam_b, qa, qb, sa, sb, thr, fixed_lam=True)
    c0 = max(robust_cost(base["resid"], thr), 1e-12)
    out = {"adopted": [], "lam_a": lam_a, "lam_b": lam_b, "F": F, "cost_pair": c0, "increase": {}}
    ok = {}
    for t, lam in lines.items():
        if lam is None or not np.isfinite(lam) or not valid_lam(np.array([lam]), r2max[0 if t == "a" else 1], conf)[0]:
            continue
        la, lb = (lam, lam_b) if t == "a" else (lam_a, lam)
        r = refine(F, la, lb, qa, qb, sa, sb, thr, fixed_lam=True)
        inc = robust_cost(r["resid"], thr) / c0 - 1.0
        out["increase"][t] = inc
        if inc < max_increase:
            ok[t] = (inc, la, lb, r["F"])
    if len(ok) == 2:
        r = refine(F, lines["a"], lines["b"], qa, qb, sa, sb, thr, fixed_lam=True)
        inc = robust_cost(r["resid"], thr) / c0 - 1.0
        out["increase"]["ab"] = inc
        if inc < max_increase:
            out.update(adopted=["a", "b"], lam_a=float(lines["a"]), lam_b=float(lines["b"]), F=r["F"])
            return out
        ok = {min(ok, key=lambda t: ok[t][0]): ok[min(ok, key=lambda t: ok[t][0])]}
    if ok:
        t, (inc, la, lb, Fr) = next(iter(ok.items()))
        out.update(adopted=[t], lam_a=float(la), lam_b=float(lb), F=Fr)
    return out
