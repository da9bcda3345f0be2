"""Two-view self-calibration: F together with one division distortion per camera, then both
focal lengths from F (principal points at the image centres).

Model (per camera, distortion centre = image centre c, scale s = max(width, height) / 2):
    q = (p - c) / s                       distorted, centred, scaled coordinates   [N x 2]
    (q_u, 1) ~ (q, 1 + lam * |q|^2)       undistorted (division model, lam dimensionless)
    (q_u_b, 1)^T F_n (q_u_a, 1) = 0       epipolar constraint, F_n in scaled coordinates

In pixels, lam / s^2 = k_pix (division parameter per squared pixel) and, once f is known,
the COLMAP SIMPLE_DIVISION parameter is k = k_pix * f^2 = lam * (f / s)^2.
The reported `F` acts on *undistorted pinhole pixels* (same f, cx, cy), i.e. the convention of
`webcam3d.camera.fundamental_from_cameras`: x_b^T F x_a = 0 with
x = c + (p - c) / (1 + k_pix |p - c|^2), homogeneous.

Solver: the 12-point linearisation (D1 + lam_a D2) v = 0 with
v = (F11..F33, lam_b F31, lam_b F32, lam_b F33); D2 has four non-zero columns, so the
generalised eigenproblem reduces to a 4 x 4 eigenproblem (vectorised over RANSAC samples).
It is exact for noise-free data. LO-RANSAC on the distorted Sampson error, then a robust
nonlinear refinement of F (rank 2: U diag(1, sigma, 0) V^T), lam_a, lam_b, then the focal
lengths by Bougnoux's formula, with their sensitivity propagated from the refinement.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass

import cv2
import numpy as np
from scipy.optimize import least_squares, minimize_scalar
from scipy.spatial.transform import Rotation

from webcam3d.camera import skew

Array = np.ndarray
log = logging.getLogger(__name__)

SAMPLE_SIZE = 12
_S = np.array([2, 5, 8, 11])  # columns of D2 that are not zero: F13, F23, F33, lam_b F33


@dataclass(frozen=True)
class TwoViewConf:
    """Options of `calibrate_two_view` (defaults in config/config.yaml, section calibration)."""

    threshold_px: float = 2.0  # inlier threshold on the distorted Sampson error (pixels)
    max_iters: int = 20000  # RANSAC samples at most
    confidence: float = 0.999
    lo_samples: int = 30  # local optimisation: inner 12-point samples from the inliers
    min_inliers: int = 30
    min_coverage: float = 0.05  # inliers' convex hull / image area, per camera
    lam_min: float = -0.7  # bounds of lam (dimensionless, scaled coordinates)
    lam_max: float = 1.0
    max_rel_focal_std: float = 0.15  # focal 1-sigma / focal above this -> unreliable
    min_axes_distance: float = 0.02  # principal-point epipolar distance (scaled units)
    max_homography_fraction: float = 0.85  # inliers explained by one homography -> unreliable
    max_anchor_residual: float = 0.05  # singular-value gap of E with a known focal (anchored mode)
    pp_radius_frac: float = 0.01  # plausible principal-point error (fraction of the long side)
    max_pp_sensitivity: float = 0.10  # focal change when the principal points move that much -> unreliable
    homography_distortion: bool = True  # dominant homography: distortions from it (see refine_homography_distortion)
    homography_fit_px: float = 2.0  # ... fitted on the matches within this (px) of the homography (0: within 2 x threshold_px)
    n_bootstrap: int = 40  # inlier resamples for the focal's stability (0: off)
    max_distortion_disagreement: float = 0.02  # vs a single-view lam: corner displacement / long side -> unreliable
    max_bootstrap_spread: float = 0.10  # half 16-84 % range of bootstrap focals / focal -> unreliable
    line_distortion_max_cost_increase: float = 0.25  # a camera's line-based (single-view) distortion is adopted when
    # holding it raises the pair's robust Sampson cost by less than this (relative); 0: never
    seed: int = 0


# ---------------------------------------------------------------- coordinates
def centre_scale(width: int, height: int) -> tuple[Array, float]:
    """Distortion centre (image centre, COLMAP pixel convention) and scale s (px)."""
    return np.array([width / 2.0, height / 2.0]), max(width, height) / 2.0


def _lift(q: Array, lam: float | Array) -> Array:
    """q [..., N x 2] -> homogeneous undistorted (q, 1 + lam |q|^2) [..., N x 3].
    lam must broadcast against q[..., 0]."""
    r2 = np.sum(q**2, axis=-1)
    w = 1.0 + np.asarray(lam) * r2
    q = np.broadcast_to(q, w.shape + (2,))
    return np.concatenate([q, w[..., None]], axis=-1)


# ---------------------------------------------------------------- minimal-ish solver
def _design(qa: Array, qb: Array) -> tuple[Array, Array]:
    """Rows of D1 [..., N x 12] and the four non-zero columns of D2 [..., N x 4]."""
    xa, ya = qa[..., 0], qa[..., 1]
    xb, yb = qb[..., 0], qb[..., 1]
    ra2, rb2 = xa**2 + ya**2, xb**2 + yb**2
    one = np.ones_like(xa)
    ha = np.stack([xa, ya, one], -1)
    hb = np.stack([xb, yb, one], -1)
    kron = (hb[..., :, None] * ha[..., None, :]).reshape(*xa.shape, 9)
    d1 = np.concatenate([kron, np.stack([rb2 * xa, rb2 * ya, rb2], -1)], -1)
    d2 = np.stack([ra2 * xb, ra2 * yb, ra2, ra2 * rb2], -1)
    return d1, d2


def solve_12pt(qa: Array, qb: Array) -> tuple[Array, Array, Array, Array]:
    """All real solutions of the 12-point problem for a batch of samples.

    qa, qb: [B x 12 x 2] scaled distorted coordinates (see module docstring).
    Returns F_n [M x 3 x 3] (unit Frobenius norm), lam_a [M], lam_b [M], sample index [M].
    """
    qa, qb = np.asarray(qa, float), np.asarray(qb, float)
    if qa.ndim == 2:
        qa, qb = qa[None], qb[None]
    if qa.shape != qb.shape or qa.shape[-2:] != (SAMPLE_SIZE, 2):
        raise ValueError(f"solve_12pt: expected [B x 12 x 2] pairs, got {qa.shape} and {qb.shape}")
    d1, d2 = _design(qa, qb)
    cond = np.linalg.cond(d1)
    good = np.isfinite(cond) & (cond < 1e12)
    if not good.any():
        return np.zeros((0, 3, 3)), np.zeros(0), np.zeros(0), np.zeros(0, int)
    idx_b = np.flatnonzero(good)
    C = np.linalg.solve(d1[good], d2[good])  # [B x 12 x 4]; v = C v_S / mu, mu = -1 / lam_a
    mu, w = np.linalg.eig(C[:, _S, :])  # [B x 4], [B x 4 x 4]
    real = (np.abs(mu.imag) <= 1e-8 * np.maximum(np.abs(mu), 1e-300)) & (np.abs(mu.real) > 1e-12)
    bi, ei = np.nonzero(real)
    if len(bi) == 0:
        return np.zeros((0, 3, 3)), np.zeros(0), np.zeros(0), np.zeros(0, int)
    mu_r = mu[bi, ei].real
    vS = w[bi, :, ei].real  # [M x 4]
    v = np.einsum("mij,mj->mi", C[bi], vS) / mu_r[:, None]
    lam_a = -1.0 / mu_r
    F = v[:, :9].reshape(-1, 3, 3)
    f3 = F[:, 2, :]
    lam_b = np.sum(v[:, 9:] * f3, axis=1) / np.maximum(np.sum(f3**2, axis=1), 1e-300)
    F = F / np.linalg.norm(F, axis=(1, 2), keepdims=True)
    return F, lam_a, lam_b, idx_b[bi]


# ---------------------------------------------------------------- errors
def sampson_distorted(F: Array, lam_a: Array, lam_b: Array, qa: Array, qb: Array, sa: float = 1.0, sb: float = 1.0) -> Array:
    """Sampson error (in pixels if sa, sb are the scales) w.r.t. the *distorted* coordinates.

    F: [3 x 3] or [M x 3 x 3]; lam_a, lam_b: scalars or [M]; qa, qb: [N x 2].
    Returns [N] or [M x N].
    """
    F = np.asarray(F, float)
    batch = F.ndim == 3
    if not batch:
        F, lam_a, lam_b = F[None], np.atleast_1d(lam_a), np.atleast_1d(lam_b)
    lam_a = np.asarray(lam_a, float)[:, None]
    lam_b = np.asarray(lam_b, float)[:, None]
    ua = _lift(qa[None], lam_a)  # [M x N x 3]
    ub = _lift(qb[None], lam_b)
    Fua = np.einsum("mij,mnj->mni", F, ua)
    Ftub = np.einsum("mji,mnj->mni", F, ub)
    g = np.sum(ub * Fua, axis=-1)
    # d g / d q_a = (F^T u_b)_{1,2} + (F^T u_b)_3 * 2 lam_a q_a  (per scaled unit -> / s for px)
    ga = (Ftub[..., :2] + Ftub[..., 2:3] * 2.0 * lam_a[..., None] * qa[None]) / sa
    gb = (Fua[..., :2] + Fua[..., 2:3] * 2.0 * lam_b[..., None] * qb[None]) / sb
    den = np.sqrt(np.sum(ga**2, -1) + np.sum(gb**2, -1))
    err = np.abs(g) / np.maximum(den, 1e-300)
    return err if batch else err[0]


# ---------------------------------------------------------------- RANSAC
def _valid_lam(lam: Array, r2max: float, conf: TwoViewConf) -> Array:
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

    def score(F, la, lb, pts=None):
        err = sampson_distorted(F, la, lb, qa, qb, sa, sb)
        return err, np.sum(np.minimum(err, thr) ** 2 - thr**2, axis=-1)  # MSAC, lower is better

    while it < min(needed, conf.max_iters):
        samples = np.array([rng.choice(n, SAMPLE_SIZE, replace=False) for _ in range(batch)])
        it += batch
        F, la, lb, si = solve_12pt(qa[samples], qb[samples])
        ok = _valid_lam(la, r2max[0], conf) & _valid_lam(lb, r2max[1], conf)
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


# ---------------------------------------------------------------- refinement
def _rank2_params(F: Array) -> tuple[Array, Array, float]:
    U, S, Vt = np.linalg.svd(F)
    if np.linalg.det(U) < 0:
        U = -U
    if np.linalg.det(Vt) < 0:
        Vt = -Vt
    return U, Vt.T, S[1] / S[0]


def _rank2_F(U0: Array, V0: Array, x: Array) -> Array:
    U = U0 @ Rotation.from_rotvec(x[0:3]).as_matrix()
    V = V0 @ Rotation.from_rotvec(x[3:6]).as_matrix()
    return U @ np.diag([1.0, x[6], 0.0]) @ V.T


def refine(F: Array, lam_a: float, lam_b: float, qa: Array, qb: Array, sa: float, sb: float, thr: float,
           lam_bounds: tuple[float, float] = (-np.inf, np.inf), fixed_lam: bool = False) -> dict:
    """Robust nonlinear refinement (soft-L1 on the distorted Sampson error, px) of a rank-2 F
    and both lam (bounded by lam_bounds; held when fixed_lam). Returns dict(F, lam_a, lam_b,
    x [9], U0, V0, jac [N x 9] (zero lam columns when held), resid)."""
    U0, V0, s2 = _rank2_params(F)
    if fixed_lam:
        def fun7(x):
            return sampson_distorted(_rank2_F(U0, V0, x), lam_a, lam_b, qa, qb, sa, sb)

        res = least_squares(fun7, np.array([0, 0, 0, 0, 0, 0, s2], float), loss="soft_l1", f_scale=thr, method="trf",
                            x_scale="jac", max_nfev=200, bounds=([-np.inf] * 6 + [0.0], [np.inf] * 6 + [1.0]))
        Fr = _rank2_F(U0, V0, res.x)
        return {"F": Fr / np.linalg.norm(Fr), "lam_a": float(lam_a), "lam_b": float(lam_b), "x": np.append(res.x, [lam_a, lam_b]),
                "U0": U0, "V0": V0, "jac": np.hstack([res.jac, np.zeros((len(res.fun), 2))]), "resid": res.fun}
    lo, hi = lam_bounds
    x0 = np.array([0, 0, 0, 0, 0, 0, s2, np.clip(lam_a, lo, hi), np.clip(lam_b, lo, hi)], float)
    bounds = ([-np.inf] * 6 + [0.0, lo, lo], [np.inf] * 6 + [1.0, hi, hi])

    def fun(x):
        return sampson_distorted(_rank2_F(U0, V0, x), x[7], x[8], qa, qb, sa, sb)

    res = least_squares(fun, x0, loss="soft_l1", f_scale=thr, method="trf", x_scale="jac", max_nfev=200, bounds=bounds)
    Fr = _rank2_F(U0, V0, res.x)
    return {"F": Fr / np.linalg.norm(Fr), "lam_a": float(res.x[7]), "lam_b": float(res.x[8]), "x": res.x, "U0": U0, "V0": V0, "jac": res.jac, "resid": res.fun}


# ---------------------------------------------------------------- focal lengths
def bougnoux_f2(F: Array) -> tuple[float, float]:
    """Squared focal lengths (f_a^2, f_b^2) from F with x_b^T F x_a = 0, principal points at
    the origin of both coordinate systems (Bougnoux 1998; Hartley & Zisserman). Units are those
    of the coordinates F acts on. NaN when a denominator vanishes."""

    def f2_first(G: Array) -> float:
        # G with x2^T G x1 = 0, returns f1^2
        p = np.array([0.0, 0.0, 1.0])
        II = np.diag([1.0, 1.0, 0.0])
        _, _, Vt = np.linalg.svd(G.T)
        e2 = Vt[-1]  # G^T e2 = 0: epipole in image 2
        num = -(p @ skew(e2) @ II @ G @ p) * (p @ G.T @ p)
        den = p @ skew(e2) @ II @ G @ II @ G.T @ p
        return float(num / den) if abs(den) > 1e-300 else float("nan")

    return f2_first(F), f2_first(F.T)


def principal_axes_distance(F: Array) -> float:
    """Sampson distance of the principal-point pair (0,0)<->(0,0) under F (scaled units).
    Zero when the optical axes are coplanar: then the focal lengths are not determined."""
    p = np.array([0.0, 0.0, 1.0])
    Fp, Ftp = F @ p, F.T @ p
    return float(abs(p @ F @ p) / np.sqrt(Fp[0] ** 2 + Fp[1] ** 2 + Ftp[0] ** 2 + Ftp[1] ** 2))


def focal_given_other(F: Array, f_known: float, known: str = "a") -> tuple[float, float]:
    """Focal of the other camera from F (scaled coordinates, principal points at the origin)
    when one focal is known (scaled units): the f that makes E = K_b^T F K_a have two equal
    singular values. Returns (f_other, residual (s1 - s2) / s1 at the optimum); well
    conditioned in many configurations where Bougnoux's two-focal formula is not."""
    if not (np.isfinite(f_known) and f_known > 0):
        return float("nan"), float("nan")

    def cost(log_f: float) -> float:
        f = np.exp(log_f)
        fa, fb = (f_known, f) if known == "a" else (f, f_known)
        sv = np.linalg.svd(np.diag([fb, fb, 1.0]) @ F @ np.diag([fa, fa, 1.0]), compute_uv=False)
        return float((sv[0] - sv[1]) / sv[0])

    grid = np.linspace(np.log(0.1), np.log(20.0), 120)
    j = int(np.argmin([cost(g) for g in grid]))
    lo, hi = grid[max(j - 1, 0)], grid[min(j + 1, len(grid) - 1)]
    res = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
    return float(np.exp(res.x)), float(res.fun)


def _sensitivity(ref: dict, focals) -> tuple[Array, Array]:
    """1-sigma of focals(x) [2] (scaled units), propagated from the refinement's Gauss-Newton
    covariance with a robust noise estimate. Returns (std [2], value [2])."""
    J = ref["jac"]
    r = ref["resid"]
    sigma2 = (1.4826 * np.median(np.abs(r))) ** 2 if len(r) else np.nan
    sigma2 = max(sigma2, 1e-24)
    cov = np.linalg.pinv(J.T @ J) * sigma2
    f0 = np.asarray(focals(ref["x"]), float)
    G = np.zeros((len(f0), len(ref["x"])))
    for i in range(len(ref["x"])):
        h = 1e-6 * max(1.0, abs(ref["x"][i]))
        xp, xm = ref["x"].copy(), ref["x"].copy()
        xp[i] += h
        xm[i] -= h
        G[:, i] = (np.asarray(focals(xp)) - np.asarray(focals(xm))) / (2 * h)
    std = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", G, cov, G), 0))
    return np.where(np.isfinite(f0), std, np.inf), f0


def _focal_sensitivity(ref: dict, sa: float, sb: float) -> tuple[Array, Array]:
    """Bougnoux focals (scaled units) and their 1-sigma: (std [2], f [2])."""

    def focals(x):
        f2 = np.array(bougnoux_f2(_rank2_F(ref["U0"], ref["V0"], x)))
        return np.sqrt(np.where(f2 > 0, f2, np.nan))

    return _sensitivity(ref, focals)


def shift_principal_points(F: Array, da: Array, db: Array) -> Array:
    """F (scaled coordinates, x_b^T F x_a = 0) in coordinates whose origins are moved by da, db
    (scaled units): q' = q - d, so F' = T_b^T F T_a with T = [[1, 0, d_x], [0, 1, d_y], [0, 0, 1]]."""
    Ta = np.array([[1, 0, da[0]], [0, 1, da[1]], [0, 0, 1.0]])
    Tb = np.array([[1, 0, db[0]], [0, 1, db[1]], [0, 0, 1.0]])
    Fs = Tb.T @ F @ Ta
    return Fs / np.linalg.norm(Fs)


def focal_pp_sensitivity(F: Array, ra: float, rb: float, n_dir: int = 8) -> float:
    """Largest relative change of a Bougnoux focal when the principal points move by ra, rb
    (scaled units) from the image centres in any of n_dir x n_dir directions; inf when f^2
    becomes <= 0 for some of them. F in scaled coordinates."""
    f2 = np.array(bougnoux_f2(F))
    if not (f2 > 0).all():
        return float("inf")
    f0 = np.sqrt(f2)
    th = np.linspace(0, 2 * np.pi, n_dir, endpoint=False)
    u = np.column_stack([np.cos(th), np.sin(th)])
    worst = 0.0
    for da in ra * u:
        for db in rb * u:
            g2 = np.array(bougnoux_f2(shift_principal_points(F, da, db)))
            if not (g2 > 0).all():
                return float("inf")
            worst = max(worst, float(np.max(np.abs(np.sqrt(g2) / f0 - 1.0))))
    return worst


def bootstrap_focals(qa: Array, qb: Array, lam_a: float, lam_b: float, n: int, seed: int = 0) -> Array:
    """Bougnoux focals [n x 2] (scaled units, NaN where f^2 <= 0) of the normalised 8-point F on
    n bootstrap resamples (multinomial weights) of the inliers qa, qb [N x 2] (scaled distorted
    coordinates), undistorted with the estimated lam_a, lam_b: the focal's sampling spread."""
    rng = np.random.default_rng(seed)
    ua = qa / (1.0 + lam_a * np.sum(qa**2, 1))[:, None]
    ub = qb / (1.0 + lam_b * np.sum(qb**2, 1))[:, None]

    def norm(u):
        m = u.mean(0)
        sc = np.sqrt(2) / max(np.mean(np.linalg.norm(u - m, axis=1)), 1e-12)
        return np.array([[sc, 0, -sc * m[0]], [0, sc, -sc * m[1]], [0, 0, 1.0]])

    Na, Nb = norm(ua), norm(ub)
    ha = np.column_stack([ua, np.ones(len(ua))]) @ Na.T
    hb = np.column_stack([ub, np.ones(len(ub))]) @ Nb.T
    A = (hb[:, :, None] * ha[:, None, :]).reshape(len(ua), 9)
    w = rng.multinomial(len(ua), np.full(len(ua), 1.0 / len(ua)), size=n).astype(float)  # [n x N]
    M = np.einsum("bn,ni,nj->bij", w, A, A)
    _, V = np.linalg.eigh(M)
    out = np.full((n, 2), np.nan)
    for i in range(n):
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


def homography_inliers(qa: Array, qb: Array, lam_a: float, lam_b: float, sa: float, sb: float, thr_px: float, seed: int = 0) -> Array:
    """Mask [N] of the correspondences (scaled distorted coordinates) that one homography
    between the undistorted images explains within thr_px (MAGSAC++)."""
    if len(qa) < 8:
        return np.zeros(len(qa), bool)
    ua = qa / (1.0 + lam_a * np.sum(qa**2, 1))[:, None] * sa
    ub = qb / (1.0 + lam_b * np.sum(qb**2, 1))[:, None] * sb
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


def refine_homography_distortion(qa: Array, qb: Array, lam_a: float, lam_b: float, sa: float, sb: float, thr: float,
                                 lam_bounds: tuple[float, float]) -> dict:
    """Both division parameters from a homography between the undistorted images (scaled
    distorted coordinates qa, qb [N x 2] of correspondences on one plane or a distant scene):
    robust (soft-L1, px) symmetric transfer error in the *distorted* images over H (8) and
    lam_a, lam_b. A point-to-point model: where one homography explains the matches it pins
    the distortions much better than the point-to-line epipolar error, whose F is then
    ill-conditioned. (Freeing the distortion centres too was tried on the croatia twin: they
    trade off with H, 1-sigma 30-40 px, so they stay at the image centres.)
    Returns dict(lam_a, lam_b, lam_std [2], rms_px, H, cost (robust))."""
    from webcam3d.camera import distort_normalized

    ua = qa / (1.0 + lam_a * np.sum(qa**2, 1))[:, None]
    ub = qb / (1.0 + lam_b * np.sum(qb**2, 1))[:, None]
    H0, _ = cv2.findHomography(ua, ub, 0)
    if H0 is None:
        return {"lam_a": lam_a, "lam_b": lam_b, "lam_std": [np.inf, np.inf], "rms_px": np.inf, "H": None, "cost": np.inf}
    H0 = H0 / H0[2, 2]
    lo, hi = lam_bounds

    def fun(x):
        H = np.append(x[:8], 1.0).reshape(3, 3)
        pa = qa / (1.0 + x[8] * np.sum(qa**2, 1))[:, None]
        pb = qb / (1.0 + x[9] * np.sum(qb**2, 1))[:, None]
        hb = np.column_stack([pa, np.ones(len(pa))]) @ H.T
        ha = np.column_stack([pb, np.ones(len(pb))]) @ np.linalg.inv(H).T
        rb = (distort_normalized(hb[:, :2] / hb[:, 2:], x[9]) - qb) * sb
        ra = (distort_normalized(ha[:, :2] / ha[:, 2:], x[8]) - qa) * sa
        r = np.concatenate([rb.ravel(), ra.ravel()])
        return np.where(np.isfinite(r), r, 1e3)

    x0 = np.concatenate([H0.ravel()[:8], [np.clip(lam_a, lo, hi), np.clip(lam_b, lo, hi)]])
    bounds = ([-np.inf] * 8 + [lo, lo], [np.inf] * 8 + [hi, hi])
    res = least_squares(fun, x0, loss="soft_l1", f_scale=thr, method="trf", x_scale="jac", max_nfev=300, bounds=bounds)
    r = res.fun.reshape(2, -1, 2)
    sigma2 = max((1.4826 * np.median(np.abs(res.fun))) ** 2, 1e-24)
    cov = np.linalg.pinv(res.jac.T @ res.jac) * sigma2
    return {"lam_a": float(res.x[8]), "lam_b": float(res.x[9]), "lam_std": np.sqrt(np.maximum(np.diag(cov)[8:10], 0)).tolist(),
            "rms_px": float(np.sqrt(np.mean(np.sum(r**2, -1)))), "H": np.append(res.x[:8], 1.0).reshape(3, 3), "cost": float(res.cost)}


# ---------------------------------------------------------------- the whole thing
def _coverage(p: Array, width: int, height: int) -> float:
    if len(p) < 3:
        return 0.0
    hull = cv2.convexHull(np.asarray(p, np.float32))
    return float(cv2.contourArea(hull) / (width * height))


def distortion_disagreement(lam_1: float, lam_2: float, width: int, height: int) -> float:
    """Pixels between where two division models (scaled coordinates, centre = image centre,
    s = long side / 2) put the undistorted image corner."""
    _c, s = centre_scale(width, height)
    r = float(np.hypot(width, height)) / 2.0 / s
    return float(abs(r / (1.0 + lam_1 * r * r) - r / (1.0 + lam_2 * r * r)) * s)


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %" if np.isfinite(x) else "no real focal"


def calibrate_two_view(
    xa: Array, xb: Array, size_a: tuple[int, int], size_b: tuple[int, int], conf: TwoViewConf = TwoViewConf(),
    f_known_a: tuple[float, float] | None = None, f_known_b: tuple[float, float] | None = None,
    lam_single_a: float | None = None, lam_single_b: float | None = None,
    lam_lines_a: float | None = None, lam_lines_b: float | None = None,
) -> dict:
    """F with two division distortions and both focal lengths from correspondences.

    xa, xb: [N x 2] distorted pixels (COLMAP convention) in images a and b;
    size_a, size_b: (width, height). Returns the record described in the module docstring:
    F (undistorted-pinhole-pixel convention, x_b^T F x_a = 0), k_a, k_b (SIMPLE_DIVISION),
    k_pix_a, k_pix_b (1/px^2), f_a, f_b, cx/cy, params_a/params_b (f, cx, cy, k), inliers
    (bool list), n_inliers, rms_sampson_px, coverage, focal std, status, reason, seconds.

    f_known_a / f_known_b: optional (f, 1-sigma) in pixels, e.g. a reliable single-view
    focal. They are used only when the two-focal solution from F is impossible or unstable:
    then the anchor's focal is kept and the other camera's focal comes from F given it
    (`focal_source` says which; `f_a_two_view`, `f_b_two_view` keep the pure two-view values).

    lam_single_a / lam_single_b: optional division parameters (scaled coordinates, as `lam`
    of a calib_single.json with status ok, same centre and scale) of an independent single-view
    estimate: when the pair's distortion moves the image corner by more than
    max_distortion_disagreement of the long side differently, the pair is unreliable (a stable
    but wrong F + distortion fit, e.g. absorbing wrong matches; WILDTRACK C2-C5).

    lam_lines_a / lam_lines_b: optional division parameters from straight lines over the whole
    image (`lam` of a calib_single.json with enough straight arcs, whatever its focal status).
    The pair's own distortion is poorly determined where F absorbs part of it (the matches may
    cover a part of the image only); a line-based one is adopted for a camera when holding it
    raises the robust Sampson cost of the inliers by less than line_distortion_max_cost_increase
    (`distortion_source_a/b` say which was used).
    """
    t0 = time.perf_counter()
    xa, xb = np.asarray(xa, float), np.asarray(xb, float)
    if xa.ndim != 2 or xa.shape[1] != 2 or xa.shape != xb.shape:
        raise ValueError(f"calibrate_two_view: expected two [N x 2] arrays, got {xa.shape} and {xb.shape}")
    (wa, ha), (wb, hb) = size_a, size_b
    ca, sa = centre_scale(wa, ha)
    cb, sb = centre_scale(wb, hb)
    rec: dict = {
        "n_matches": int(len(xa)),
        "width_a": wa, "height_a": ha, "width_b": wb, "height_b": hb,
        "cx_a": ca[0], "cy_a": ca[1], "cx_b": cb[0], "cy_b": cb[1],
        "scale_a": sa, "scale_b": sb,
        "F": None, "k_a": np.nan, "k_b": np.nan, "k_pix_a": np.nan, "k_pix_b": np.nan,
        "f_a": np.nan, "f_b": np.nan, "f_a_std": np.nan, "f_b_std": np.nan,
        "params_a": None, "params_b": None,
        "n_inliers": 0, "inliers": [], "rms_sampson_px": np.nan,
        "coverage_a": 0.0, "coverage_b": 0.0, "axes_distance": np.nan, "homography_fraction": np.nan,
        "f_a_two_view": np.nan, "f_b_two_view": np.nan, "focal_rel_std": np.nan,
        "focal_pp_sensitivity": np.nan, "focal_bootstrap_spread": [np.nan, np.nan], "focal_source": None, "anchored": None,
        "focal_method_a": None, "focal_method_b": None, "pure": None, "distortion_source_a": None, "distortion_source_b": None,
        "conf": asdict(conf),
    }

    def done(status: str, reason: str) -> dict:
        rec["status"], rec["reason"] = status, reason
        rec["seconds"] = time.perf_counter() - t0
        log.info("two-view calibration: %s (%s) in %.2f s", status, reason, rec["seconds"])
        return rec

    ok = np.isfinite(xa).all(1) & np.isfinite(xb).all(1)
    if ok.sum() < max(conf.min_inliers, SAMPLE_SIZE):
        return done("failed", f"too few matches ({int(ok.sum())} < {max(conf.min_inliers, SAMPLE_SIZE)})")
    qa_all, qb_all = (xa - ca) / sa, (xb - cb) / sb
    qa, qb = qa_all[ok], qb_all[ok]
    r2max = (float(np.sum((np.array([wa, ha]) / 2 / sa) ** 2)), float(np.sum((np.array([wb, hb]) / 2 / sb) ** 2)))
    best = ransac_12pt(qa, qb, sa, sb, r2max, conf)
    if best is None:
        return done("failed", "RANSAC found no valid hypothesis")
    rec["ransac_iters"] = best["iters"]
    inl = best["inliers"]
    if inl.sum() < conf.min_inliers:
        return done("failed", f"too few inliers ({int(inl.sum())} < {conf.min_inliers})")
    # refine on inliers, re-select inliers, refine again (lam within the physical range)
    lam_bounds = (max(conf.lam_min, -0.9 / max(r2max)), conf.lam_max)
    ref = None
    F, la, lb = best["F"], best["lam_a"], best["lam_b"]
    for _ in range(2):
        ref = refine(F, la, lb, qa[inl], qb[inl], sa, sb, conf.threshold_px, lam_bounds)
        F, la, lb = ref["F"], ref["lam_a"], ref["lam_b"]
        err = sampson_distorted(F, la, lb, qa, qb, sa, sb)
        inl = err < conf.threshold_px
        if inl.sum() < conf.min_inliers:
            return done("failed", f"too few inliers after refinement ({int(inl.sum())})")
    ref = refine(F, la, lb, qa[inl], qb[inl], sa, sb, conf.threshold_px, lam_bounds)
    F, la, lb = ref["F"], ref["lam_a"], ref["lam_b"]
    if not (_valid_lam(np.array([la]), r2max[0], conf)[0] and _valid_lam(np.array([lb]), r2max[1], conf)[0]):
        rec["lam_a"], rec["lam_b"] = la, lb
        return done("failed", f"refined distortion out of the physical range (lam_a={la:.3g}, lam_b={lb:.3g})")
    err = sampson_distorted(F, la, lb, qa, qb, sa, sb)
    inl = err < conf.threshold_px
    full_inl = np.zeros(len(xa), bool)
    full_inl[np.flatnonzero(ok)[inl]] = True
    rec["inliers"] = full_inl.tolist()
    rec["n_inliers"] = int(inl.sum())
    rec["rms_sampson_px"] = float(np.sqrt(np.mean(err[inl] ** 2)))
    rec["lam_a"], rec["lam_b"] = la, lb
    rec["k_pix_a"], rec["k_pix_b"] = la / sa**2, lb / sb**2
    Ta = np.array([[1 / sa, 0, -ca[0] / sa], [0, 1 / sa, -ca[1] / sa], [0, 0, 1]])
    Tb = np.array([[1 / sb, 0, -cb[0] / sb], [0, 1 / sb, -cb[1] / sb], [0, 0, 1]])
    Fp = Tb.T @ F @ Ta
    rec["F"] = Fp / np.linalg.norm(Fp)
    rec["F_scaled"] = F
    rec["coverage_a"] = _coverage(xa[full_inl], wa, ha)
    rec["coverage_b"] = _coverage(xb[full_inl], wb, hb)
    rec["axes_distance"] = principal_axes_distance(F)

    def refit_held(F: Array, la: float, lb: float) -> tuple[dict, Array, Array]:
        """F refit on the inliers with the distortions la, lb held; the record's F, distortion
        and Sampson fields follow. Returns (refinement, F, Sampson errors of all matches)."""
        ref = refine(F, la, lb, qa[inl], qb[inl], sa, sb, conf.threshold_px, lam_bounds, fixed_lam=True)
        F = ref["F"]
        err = sampson_distorted(F, la, lb, qa, qb, sa, sb)
        rec["rms_sampson_px"] = float(np.sqrt(np.mean(err[inl] ** 2)))
        rec["lam_a"], rec["lam_b"] = la, lb
        rec["k_pix_a"], rec["k_pix_b"] = la / sa**2, lb / sb**2
        Fp = Tb.T @ F @ Ta
        rec["F"], rec["F_scaled"] = Fp / np.linalg.norm(Fp), F
        rec["axes_distance"] = principal_axes_distance(F)
        return ref, F, err

    hthr = 2 * conf.threshold_px
    hmask = homography_inliers(qa[inl], qb[inl], la, lb, sa, sb, hthr, conf.seed)
    rec["distortion_source"] = "fundamental"
    hd = None
    if conf.homography_distortion:
        # does one homography with its own distortions explain the inliers? (the epipolar
        # distortions are unreliable exactly then, so do not judge with them alone)
        sub = np.flatnonzero(inl)
        sub = np.random.default_rng(conf.seed).choice(sub, min(len(sub), 600), replace=False)  # a check: 600 are plenty
        cands = [refine_homography_distortion(qa[sub], qb[sub], l0a, l0b, sa, sb, conf.threshold_px, lam_bounds)
                 for l0a, l0b in ((la, lb), (0.0, 0.0))]
        hd = min(cands, key=lambda h: h["cost"])
        hm2 = homography_inliers(qa[inl], qb[inl], hd["lam_a"], hd["lam_b"], sa, sb, hthr, conf.seed)
        if hm2.mean() > hmask.mean():
            hmask = hm2
    rec["homography_fraction"] = float(hmask.mean())
    if hd is not None and rec["homography_fraction"] > conf.max_homography_fraction and hmask.sum() >= conf.min_inliers:
        hsel = hmask
        if conf.homography_fit_px > 0:  # fit the distortions on the points nearest to the homography only
            hsel = homography_inliers(qa[inl], qb[inl], hd["lam_a"], hd["lam_b"], sa, sb, conf.homography_fit_px, conf.seed)
            hsel = hsel if hsel.sum() >= conf.min_inliers else hmask
        hd = refine_homography_distortion(qa[inl][hsel], qb[inl][hsel], hd["lam_a"], hd["lam_b"], sa, sb,
                                          min(conf.threshold_px, conf.homography_fit_px or conf.threshold_px), lam_bounds)
        rec["homography_distortion"] = {k: hd[k] for k in ("lam_a", "lam_b", "lam_std", "rms_px")}
        if hd["rms_px"] < 2 * conf.threshold_px and _valid_lam(np.array([hd["lam_a"]]), r2max[0], conf)[0] and \
                _valid_lam(np.array([hd["lam_b"]]), r2max[1], conf)[0]:
            la, lb = hd["lam_a"], hd["lam_b"]
            ref, F, err = refit_held(F, la, lb)
            rec["distortion_source"] = (f"homography: one homography explains {rec['homography_fraction']:.0%} of the inliers, "
                                        f"distortions from it (rms {hd['rms_px']:.2f} px), F refit with them held")

    if rec["n_inliers"] < conf.min_inliers:
        return done("failed", f"too few inliers ({rec['n_inliers']} < {conf.min_inliers})")
    rec["distortion_source_a"] = rec["distortion_source_b"] = "pair"
    lines = {"a": lam_lines_a, "b": lam_lines_b}
    if conf.line_distortion_max_cost_increase > 0 and any(v is not None and np.isfinite(v) for v in lines.values()):
        ad = adopt_line_distortion(F, la, lb, qa[inl], qb[inl], sa, sb, conf.threshold_px, lines,
                                   conf.line_distortion_max_cost_increase, r2max, conf)
        rec["line_distortion"] = {k: v for k, v in ad.items() if k != "F"}
        if ad["adopted"]:
            F, la, lb = ad["F"], ad["lam_a"], ad["lam_b"]
            for t in ad["adopted"]:
                rec[f"distortion_source_{t}"] = "lines (single view)"
            ref, F, err = refit_held(F, la, lb)
    f2a, f2b = bougnoux_f2(F)
    std, _fq = _focal_sensitivity(ref, sa, sb)
    geometry = []  # problems of the pair's geometry, whatever gives the focal lengths
    if min(rec["coverage_a"], rec["coverage_b"]) < conf.min_coverage:
        geometry.append(f"inliers cover only {min(rec['coverage_a'], rec['coverage_b']):.1%} of an image")
    if rec["homography_fraction"] > conf.max_homography_fraction:
        geometry.append(f"scene nearly planar or distant: one homography explains {rec['homography_fraction']:.0%} "
                        "of the inliers, F and focal lengths are ill-conditioned")
    focal = []  # problems of the two-focal (Bougnoux) solution
    fa = np.sqrt(f2a) * sa if f2a > 0 else np.nan
    fb = np.sqrt(f2b) * sb if f2b > 0 else np.nan
    rec["f_a_two_view"], rec["f_b_two_view"] = fa, fb
    if not (f2a > 0 and f2b > 0):
        focal.append(f"focal from F impossible (f_a^2={f2a:.3g}, f_b^2={f2b:.3g} in scaled units)")
        rel = np.inf
    else:
        rec["f_a_two_view_std"], rec["f_b_two_view_std"] = std[0] * sa, std[1] * sb
        rel = float(max(std[0] / np.sqrt(f2a), std[1] / np.sqrt(f2b)))
        if rec["axes_distance"] < conf.min_axes_distance:
            focal.append(f"optical axes nearly coplanar (principal-point epipolar distance {rec['axes_distance']:.3g})")
        if not np.isfinite(rel) or rel > conf.max_rel_focal_std:
            focal.append(f"focal from F unstable (relative 1-sigma {rel:.2f} > {conf.max_rel_focal_std})")
        f0 = np.sqrt([f2a, f2b])
        pp = focal_pp_sensitivity(F, conf.pp_radius_frac * max(wa, ha) / sa, conf.pp_radius_frac * max(wb, hb) / sb)
        rec["focal_pp_sensitivity"] = pp
        if pp > conf.max_pp_sensitivity:
            focal.append(f"focal depends on the unknown principal points: moving them by {100 * conf.pp_radius_frac:.0f} % of the "
                         f"image size changes a focal by {'more than 100' if not np.isfinite(pp) else f'{100 * pp:.0f}'} %")
        if conf.n_bootstrap > 0:
            spread = bootstrap_spread(bootstrap_focals(qa[inl], qb[inl], la, lb, conf.n_bootstrap, conf.seed), f0)
            rec["focal_bootstrap_spread"] = spread.tolist()
            if spread.max() > conf.max_bootstrap_spread:
                focal.append(f"focal from F not stable under resampling the inliers (bootstrap spread "
                             f"{_pct(spread[0])} / {_pct(spread[1])})")
    rec["focal_rel_std"] = rel
    rec["focal_source"] = "two-view"
    # the pure two-view result (both focals from F alone), whatever the anchor does below
    pure_ok = np.isfinite(fa) and np.isfinite(fb)
    pure_problems = focal + geometry
    pure_dist = [f"distortion of camera {t} disagrees with its single-view estimate (image corner {d:.0f} px apart)"
                 for t, lam_s, lam_t, w_, h_ in (("a", lam_single_a, la, wa, ha), ("b", lam_single_b, lb, wb, hb))
                 if lam_s is not None and np.isfinite(lam_s)
                 for d in [distortion_disagreement(lam_t, lam_s, w_, h_)] if d > conf.max_distortion_disagreement * max(w_, h_)]
    pure_problems = pure_problems + pure_dist
    rec["pure"] = {
        "status": "failed" if not pure_ok else ("unreliable" if pure_problems else "ok"),
        "reason": "; ".join(pure_problems) or "ok",
        "f_a": fa, "f_b": fb,
        "f_a_std": std[0] * sa if pure_ok else np.nan, "f_b_std": std[1] * sb if pure_ok else np.nan,
        "lam_a": la, "lam_b": lb, "k_pix_a": la / sa**2, "k_pix_b": lb / sb**2,
        "k_a": la * (fa / sa) ** 2 if pure_ok else np.nan, "k_b": lb * (fb / sb) ** 2 if pure_ok else np.nan,
        "F": rec["F"],
    }
    if focal and (f_known_a is not None or f_known_b is not None):
        anch = _anchored(ref, F, sa, sb, f_known_a, f_known_b, conf, (qa[inl], qb[inl], conf.threshold_px, lam_bounds),
                         (lam_single_a if f_known_a is not None else None, lam_single_b if f_known_b is not None else None))
        rec["anchored"] = anch
        if anch["ok"]:
            fa, fb, rel = anch["f_a"], anch["f_b"], anch["rel_std"]
            if anch.get("refined"):
                la, lb = anch["lam_a"], anch["lam_b"]
                rec["lam_a"], rec["lam_b"] = la, lb
                rec["k_pix_a"], rec["k_pix_b"] = la / sa**2, lb / sb**2
                Fp = Tb.T @ anch.pop("F_scaled") @ Ta
                rec["F_two_view"], rec["F"] = rec["F"], Fp / np.linalg.norm(Fp)
            rec["focal_source"] = anch["source"]
            geometry.append(f"two-view focal not used ({'; '.join(focal)}); {anch['source']}")
            focal = []
        else:
            focal.append(f"anchored focal not usable either ({anch['reason']})")
    elif f_known_a is not None or f_known_b is not None:
        # both are available: the anchored focals are kept for comparison, and a pure two-view
        # result they contradict (3 sigma) is not trusted
        anch = _anchored(ref, F, sa, sb, f_known_a, f_known_b, conf, (qa[inl], qb[inl], conf.threshold_px, lam_bounds),
                         (lam_single_a if f_known_a is not None else None, lam_single_b if f_known_b is not None else None))
        anch.pop("F_scaled", None)
        rec["anchored"] = anch
        if anch["ok"]:
            for t, fp, sp in (("a", fa, std[0] * sa), ("b", fb, std[1] * sb)):
                d = abs(fp - anch[f"f_{t}"])
                if d > 3.0 * np.hypot(sp, anch[f"f_{t}_std"]):
                    focal.append(f"two-view focal of camera {t} ({fp:.0f} px) contradicts the anchored one ({anch[f'f_{t}']:.0f} px)")
    if rec["focal_source"] == "two-view":
        rec["focal_method_a"] = rec["focal_method_b"] = "two_view" if np.isfinite(fa) and np.isfinite(fb) else None
    else:
        known = rec["anchored"]["known"]
        rec[f"focal_method_{known}"] = "single_view"
        rec[f"focal_method_{'b' if known == 'a' else 'a'}"] = "from_F_given_other"
    if np.isfinite(fa) and np.isfinite(fb):
        rec["f_a"], rec["f_b"] = fa, fb
        rec["f_a_std"], rec["f_b_std"] = (std[0] * sa, std[1] * sb) if rec["focal_source"] == "two-view" else (
            rec["anchored"]["f_a_std"], rec["anchored"]["f_b_std"])
        rec["k_a"], rec["k_b"] = la * (fa / sa) ** 2, lb * (fb / sb) ** 2
        rec["params_a"] = [fa, ca[0], ca[1], rec["k_a"]]
        rec["params_b"] = [fb, cb[0], cb[1], rec["k_b"]]
    for tag, lam_s, lam_t, w_, h_, s_ in (("a", lam_single_a, la, wa, ha, sa), ("b", lam_single_b, lb, wb, hb, sb)):
        if lam_s is None or not np.isfinite(lam_s):
            continue
        d = distortion_disagreement(lam_t, lam_s, w_, h_)
        rec[f"distortion_vs_single_{tag}_px"] = d
        if d > conf.max_distortion_disagreement * max(w_, h_):
            geometry.append(f"distortion of camera {tag} disagrees with its single-view estimate (image corner {d:.0f} px apart)")
    problems = focal + geometry
    if not (np.isfinite(fa) and np.isfinite(fb)):
        return done("failed", "; ".join(problems + ["F and distortions kept, no focal lengths"]))
    if focal or any(not g.startswith("two-view focal not used") for g in geometry):
        return done("unreliable", "; ".join(problems))
    note = f" ({geometry[0]})" if geometry else ""
    return done("ok", f"{rec['n_inliers']}/{len(xa)} inliers, rms {rec['rms_sampson_px']:.2f} px{note}")


def _robust_cost(resid: Array, thr: float) -> float:
    """Soft-L1 cost (as the refinements) of Sampson residuals (px)."""
    return float(np.sum(2.0 * (np.sqrt(1.0 + (resid / thr) ** 2) - 1.0)))


def adopt_line_distortion(F: Array, lam_a: float, lam_b: float, qa: Array, qb: Array, sa: float, sb: float, thr: float,
                          lines: dict, max_increase: float, r2max: tuple[float, float], conf: TwoViewConf) -> dict:
    """Which line-based distortions (lines = {"a": lam or None, "b": ...}, scaled coordinates)
    the pair's inliers qa, qb accept: holding them (F refitted, both lam held) must raise the
    robust Sampson cost by less than max_increase relative to the pair's own lam_a, lam_b.
    Each camera is tried alone, then both together when both pass. Returns dict(adopted (list of
    "a"/"b"), lam_a, lam_b, F, cost_pair, costs (per trial, relative increase))."""
    base = refine(F, lam_a, lam_b, qa, qb, sa, sb, thr, fixed_lam=True)
    c0 = max(_robust_cost(base["resid"], thr), 1e-12)
    out = {"adopted": [], "lam_a": lam_a, "lam_b": lam_b, "F": F, "cost_pair": c0, "increase": {}}
    ok = {}
    for t, lam in lines.items():
        if lam is None or not np.isfinite(lam) or not _valid_lam(np.array([lam]), r2max[0 if t == "a" else 1], conf)[0]:
            continue
        la, lb = (lam, lam_b) if t == "a" else (lam_a, lam)
        r = refine(F, la, lb, qa, qb, sa, sb, thr, fixed_lam=True)
        inc = _robust_cost(r["resid"], thr) / c0 - 1.0
        out["increase"][t] = inc
        if inc < max_increase:
            ok[t] = (inc, la, lb, r["F"])
    if len(ok) == 2:
        r = refine(F, lines["a"], lines["b"], qa, qb, sa, sb, thr, fixed_lam=True)
        inc = _robust_cost(r["resid"], thr) / c0 - 1.0
        out["increase"]["ab"] = inc
        if inc < max_increase:
            out.update(adopted=["a", "b"], lam_a=float(lines["a"]), lam_b=float(lines["b"]), F=r["F"])
            return out
        ok = {min(ok, key=lambda t: ok[t][0]): ok[min(ok, key=lambda t: ok[t][0])]}
    if ok:
        t, (inc, la, lb, Fr) = next(iter(ok.items()))
        out.update(adopted=[t], lam_a=float(la), lam_b=float(lb), F=Fr)
    return out


def refine_known_focal(F: Array, lam_a: float, lam_b: float, f_known: float, f_other0: float, known: str,
                       qa: Array, qb: Array, sa: float, sb: float, thr: float, lam_bounds: tuple[float, float],
                       lam_known: float | None = None) -> dict:
    """Robust refinement with one focal fixed (scaled units): F = K_b^-T [t]x R K_a^-1 with
    R, unit t, the other focal and both lam free (8 parameters), distorted Sampson error.
    lam_known: hold the known camera's distortion at this value too (its single-view estimate,
    from lines over the whole image; the matches may cover only part of it).
    Returns dict(f_other, lam_a, lam_b, F, x, jac, resid, rms)."""
    fa0, fb0 = (f_known, f_other0) if known == "a" else (f_other0, f_known)
    E = np.diag([fb0, fb0, 1.0]) @ F @ np.diag([fa0, fa0, 1.0])
    U, _S, Vt = np.linalg.svd(E)
    if np.linalg.det(U) < 0:
        U = -U
    if np.linalg.det(Vt) < 0:
        Vt = -Vt
    W = np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]])
    R0, t0 = U @ W @ Vt, U[:, 2]
    B = np.linalg.svd(t0[None])[2][1:].T  # tangent basis of the unit sphere at t0 [3 x 2]
    lo, hi = lam_bounds

    def model(x):
        R = R0 @ Rotation.from_rotvec(x[:3]).as_matrix()
        t = t0 + B @ x[3:5]
        t = t / np.linalg.norm(t)
        fo = np.exp(x[5])
        fa, fb = (f_known, fo) if known == "a" else (fo, f_known)
        tx = np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])
        Fm = np.diag([1 / fb, 1 / fb, 1.0]) @ tx @ R @ np.diag([1 / fa, 1 / fa, 1.0])
        return Fm / np.linalg.norm(Fm)

    held = lam_known is not None and np.isfinite(lam_known)
    ik = 6 if known == "a" else 7  # index of the known camera's lam in x

    def full(x):
        return np.insert(x, ik, lam_known) if held else x

    def fun(x):
        x = full(x)
        return sampson_distorted(model(x), x[6], x[7], qa, qb, sa, sb)

    x0 = np.array([0, 0, 0, 0, 0, np.log(f_other0), np.clip(lam_a, lo, hi), np.clip(lam_b, lo, hi)], float)
    bounds = ([-np.inf] * 5 + [np.log(0.05), lo, lo], [np.inf] * 5 + [np.log(50.0), hi, hi])
    if held:
        x0 = np.delete(x0, ik)
        bounds = (bounds[0][:ik] + bounds[0][ik + 1:], bounds[1][:ik] + bounds[1][ik + 1:])
    res = least_squares(fun, x0, loss="soft_l1", f_scale=thr, method="trf", x_scale="jac", max_nfev=200, bounds=bounds)
    res.x = full(res.x)
    r = res.fun
    sigma2 = max((1.4826 * np.median(np.abs(r))) ** 2, 1e-24)
    cov = np.linalg.pinv(res.jac.T @ res.jac) * sigma2
    return {"f_other": float(np.exp(res.x[5])), "f_other_std": float(np.exp(res.x[5]) * np.sqrt(max(cov[5, 5], 0))),
            "lam_a": float(res.x[6]), "lam_b": float(res.x[7]), "F": model(res.x), "resid": r,
            "rms": float(np.sqrt(np.mean(r**2)))}


def anchored_pp_sensitivity(F: Array, f_known: float, known: str, ra: float, rb: float, n_dir: int = 4) -> float:
    """Largest relative change of the other focal from F given f_known (scaled units) when the
    principal points move by ra, rb (scaled units) in n_dir x n_dir directions."""
    f0, _ = focal_given_other(F, f_known, known)
    if not np.isfinite(f0):
        return float("inf")
    th = np.linspace(0, 2 * np.pi, n_dir, endpoint=False)
    u = np.column_stack([np.cos(th), np.sin(th)])
    worst = 0.0
    for da in ra * u:
        for db in rb * u:
            f, _ = focal_given_other(shift_principal_points(F, da, db), f_known, known)
            worst = max(worst, abs(f / f0 - 1.0) if np.isfinite(f) else np.inf)
    return worst


def _dfo_dfk(kr: dict, fk: float, side: str, F: Array) -> float:
    """d f_other / d f_known of the singular-value-gap solution (for the anchor's uncertainty)."""
    h = 1e-4 * fk
    return (focal_given_other(F, fk + h, side)[0] - focal_given_other(F, fk - h, side)[0]) / (2 * h)


def _anchored(ref: dict, F: Array, sa: float, sb: float, f_known_a, f_known_b, conf: TwoViewConf,
              data: tuple | None = None, lam_known: tuple[float | None, float | None] = (None, None)) -> dict:
    """The other focal from F given one known focal (pixels, with 1-sigma): the known one
    with the smaller relative uncertainty anchors. Returns a dict with ok, f_a, f_b (px),
    their 1-sigma, rel_std, residual, source, reason."""
    cands = [(fk[1] / fk[0], side, fk) for side, fk in (("a", f_known_a), ("b", f_known_b))
             if fk is not None and np.isfinite(fk[0]) and fk[0] > 0]
    if not cands:
        return {"ok": False, "reason": "no usable known focal"}
    _, side, (fk, fk_std) = min(cands)
    s_known, s_other = (sa, sb) if side == "a" else (sb, sa)
    other = "b" if side == "a" else "a"
    f_o, resid = focal_given_other(F, fk / s_known, side)
    if data is not None and np.isfinite(f_o):
        qa, qb, thr, lam_bounds = data
        lk = lam_known[0 if side == "a" else 1]
        kr = refine_known_focal(F, ref["lam_a"], ref["lam_b"], fk / s_known, f_o, side, qa, qb, sa, sb, thr, lam_bounds, lk)
        f_k = kr["f_other"]
        std_o = float(np.hypot(kr["f_other_std"], _dfo_dfk(kr, fk / s_known, side, F) * (fk_std if np.isfinite(fk_std) else 0.0) / s_known)) * s_other
        rel = std_o / (f_k * s_other)
        resid_k = kr["rms"]
        out = {"known": side, "f_known": fk, "f_known_std": fk_std, "refined": True, "rms_sampson_px": resid_k,
               "residual": resid, "rel_std": max(rel, fk_std / fk if np.isfinite(fk_std) else 0.0),
               f"f_{side}": fk, f"f_{other}": f_k * s_other, f"f_{side}_std": fk_std, f"f_{other}_std": std_o,
               "lam_a": kr["lam_a"], "lam_b": kr["lam_b"],
               "lam_known_held": lk is not None and bool(np.isfinite(lk)),
               "source": f"f_{side} from single view, f_{other} from the pair refined with f_{side} fixed"
                         + (f" (and camera {side}'s single-view distortion)" if lk is not None and np.isfinite(lk) else "")}
        problems = []
        sens = anchored_pp_sensitivity(kr["F"], fk / s_known, side, conf.pp_radius_frac * 2.0, conf.pp_radius_frac * 2.0)
        out["focal_pp_sensitivity"] = sens
        if sens > conf.max_pp_sensitivity:
            problems.append(f"anchored focal depends on the unknown principal points ({'more than 100' if not np.isfinite(sens) else f'{100 * sens:.0f}'} % "
                            f"for {100 * conf.pp_radius_frac:.0f} % of the image size)")
        if resid_k > 1.5 * float(np.sqrt(np.mean(ref["resid"] ** 2))) + 0.1:
            problems.append(f"fixed focal does not fit the matches (rms {resid_k:.2f} px)")
        if rel > conf.max_rel_focal_std:
            problems.append(f"focal given f_{side} unstable (relative 1-sigma {rel:.2f})")
        out["ok"] = not problems
        out["reason"] = "; ".join(problems) or "ok"
        out["F_scaled"] = kr["F"]
        return out

    def focals(x):
        return [focal_given_other(_rank2_F(ref["U0"], ref["V0"], x), fk / s_known, side)[0]]

    std_F, _ = _sensitivity(ref, focals)
    h = 1e-4 * fk / s_known
    df = (focal_given_other(F, fk / s_known + h, side)[0] - focal_given_other(F, fk / s_known - h, side)[0]) / (2 * h)
    std_o = float(np.hypot(std_F[0], df * (fk_std if np.isfinite(fk_std) else 0.0) / s_known)) * s_other
    f_o *= s_other
    rel = std_o / f_o if np.isfinite(f_o) else np.inf
    out = {"known": side, "f_known": fk, "f_known_std": fk_std, f"f_{other}_from_F": f_o, "residual": resid,
           "rel_std": max(rel, fk_std / fk if np.isfinite(fk_std) else 0.0),
           f"f_{side}": fk, f"f_{other}": f_o, f"f_{side}_std": fk_std, f"f_{other}_std": std_o,
           "source": f"f_{side} from single view, f_{other} from F given f_{side}"}
    problems = []
    if not np.isfinite(f_o):
        problems.append("no solution")
    if resid > conf.max_anchor_residual:
        problems.append(f"E not essential with the known focal (singular-value gap {resid:.2f})")
    if rel > conf.max_rel_focal_std:
        problems.append(f"focal from F given f_{side} unstable (relative 1-sigma {rel:.2f})")
    out["ok"] = not problems
    out["reason"] = "; ".join(problems) or "ok"
    return out
