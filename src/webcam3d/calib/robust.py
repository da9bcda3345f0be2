"""Robust estimation for the two-view calibration: LO-RANSAC with the 12-point solver on the
distorted Sampson error (MSAC score), and the bootstrap spread of the focal lengths."""

from __future__ import annotations

import numpy as np

from webcam3d.calib.focal import bougnoux_f2
from webcam3d.calib.options import TwoViewConf
from webcam3d.calib.solver import SAMPLE_SIZE, sampson_distorted, solve_12pt
from webcam3d.geometry import hartley, undistort_normalized

Array = np.ndarray


def valid_lam(lam: Array, r2max: float, conf: TwoViewConf) -> Array:
    """Mask of division parameters within the bounds of conf whose undistortion stays
    positive up to the squared image radius r2max (scaled units)."""
    return (lam >= conf.lam_min) & (lam <= conf.lam_max) & (1.0 + lam * r2max > 0.1)


def ransac_12pt(qa: Array, qb: Array, sa: float, sb: float, r2max: tuple[float, float], conf: TwoViewConf) -> dict | None:
    """LO-RANSAC with the 12-point solver. Returns dict(F, lam_a, lam_b, inliers, iters) or None."""
    n = len(qa)
    if n < SAMPLE_SIZE:
        return None
    rng = np.random.default_rng(conf.seed)
    thr = conf.threshold_px
    best: dict | None = None
    needed, it, batch = conf.max_iters, 0, 64

    def score(F, la, lb):
        err = sampson_distorted(F, la, lb, qa, qb, sa, sb)
        return err, np.sum(np.minimum(err, thr) ** 2 - thr**2, axis=-1)  # MSAC, lower is better

    while it < min(needed, conf.max_iters):
        samples = np.array([rng.choice(n, SAMPLE_SIZE, replace=False) for _ in range(batch)])
        it += batch
        F, la, lb, si = solve_12pt(qa[samples], qb[samples])
        ok = valid_lam(la, r2max[0], conf) & valid_lam(lb, r2max[1], conf)
        if not ok.any():
            continue
        F, la, lb = F[ok], la[ok], lb[ok]
        err, cost = score(F, la, lb)
        j = int(np.argmin(cost))
        if best is None or cost[j] < best["cost"]:
            cand = {"F": F[j], "lam_a": la[j], "lam_b": lb[j], "cost": cost[j], "inliers": err[j] < thr}
            cand = _local_opt(cand, qa, qb, rng, score, conf)
            best = cand
            w = best["inliers"].mean()
            needed = _ransac_needed(w, conf.confidence, conf.max_iters)
    if best is not None:
        best["iters"] = it
    return best


def _ransac_needed(w: float, confidence: float, max_iters: int) -> int:
    """Samples needed for `confidence` at inlier fraction w (12-point samples), at most max_iters
    (also when w**12 underflows next to 1, where the textbook formula divides by log(1) = 0)."""
    p = w**SAMPLE_SIZE
    if not (p > 1e-15):
        return max_iters
    if p >= 1.0:
        return SAMPLE_SIZE
    return int(min(max_iters, np.ceil(np.log(1 - confidence) / np.log1p(-p))))


def _local_opt(cand: dict, qa: Array, qb: Array, rng, score, conf: TwoViewConf) -> dict:
    """Inner RANSAC: 12-point samples drawn from the current inliers (LO-RANSAC)."""
    inl = np.flatnonzero(cand["inliers"])
    if len(inl) < 2 * SAMPLE_SIZE or conf.lo_samples <= 0:
        return cand
    for _ in range(2):
        samples = np.array([rng.choice(inl, SAMPLE_SIZE, replace=False) for _ in range(conf.lo_samples)])
        F, la, lb, _si = solve_12pt(qa[samples], qb[samples])
        if len(F) == 0:
            break
        err, cost = score(F, la, lb)
        j = int(np.argmin(cost))
        if cost[j] >= cand["cost"]:
            break
        cand = {"F": F[j], "lam_a": la[j], "lam_b": lb[j], "cost": cost[j], "inliers": err[j] < conf.threshold_px}
        inl = np.flatnonzero(cand["inliers"])
    return cand


def bootstrap_focals(qa: Array, qb: Array, lam_a: float, lam_b: float, n: int, seed: int = 0) -> Array:
    """Bougnoux focals [n x 2] (scaled units, NaN where f^2 <= 0) of the normalised 8-point F on
    n bootstrap resamples (multinomial weights) of the inliers qa, qb [N x 2] (scaled distorted
    coordinates), undistorted with the estimated lam_a, lam_b: the focal's sampling spread."""
    rng = np.random.default_rng(seed)
    ua = undistort_normalized(qa, lam_a)
    ub = undistort_normalized(qb, lam_b)
    Na, Nb = hartley(ua), hartley(ub)
    ha = np.column_stack([ua, np.ones(len(ua))]) @ Na.T
    hb = np.column_stack([ub, np.ones(len(ub))]) @ Nb.T
    A = (hb[:, :, None] * ha[:, None, :]).reshape(len(ua), 9)
    w = rng.multinomial(len(ua), np.full(len(ua), 1.0 / len(ua)), size=n).astype(float)  # [n x N]
    M = np.einsum("bn,ni,nj->bij", w, A, A)
    _, V = np.linalg.eigh(M)
    out = np.full((n, 2), np.nan)
    for i in range(n):
        # the rank-2 projection without rescaling (geometry.rank2 also normalises it): F is
        # normalised once, after undoing the Hartley normalisation
        U, S, Vt = np.linalg.svd(V[i, :, 0].reshape(3, 3))
        F = Nb.T @ (U @ np.diag([S[0], S[1], 0.0]) @ Vt) @ Na
        f2 = np.array(bougnoux_f2(F / np.linalg.norm(F)))
        out[i] = np.where(f2 > 0, np.sqrt(np.abs(f2)), np.nan)
    return out


def bootstrap_spread(fb: Array, f_ref: Array) -> Array:
    """Per camera: half the 16-84 % range of bootstrap focals fb [n x 2] relative to f_ref [2],
    inf when more than 16 % of the resamples give no real focal."""
    fb = np.asarray(fb, float)
    out = np.full(fb.shape[1], np.inf)
    for j in range(fb.shape[1]):
        v = np.sort(np.where(np.isfinite(fb[:, j]), fb[:, j], np.inf))  # no real focal counts as +inf
        lo, hi = v[int(np.floor(0.16 * (len(v) - 1)))], v[int(np.ceil(0.84 * (len(v) - 1)))]
        if np.isfinite(hi):
            out[j] = 0.5 * (hi - lo) / f_ref[j]
    return out
