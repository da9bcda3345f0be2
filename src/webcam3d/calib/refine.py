"""Robust nonlinear refinement of F (rank 2: U diag(1, sigma, 0) V^T) and both division
parameters on the distorted Sampson error (scaled coordinates, see webcam3d.calib.coords)."""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from webcam3d.calib.solver import sampson_distorted

Array = np.ndarray


def rank2_params(F: Array) -> tuple[Array, Array, float]:
    """(U, V, sigma_2 / sigma_1) of F's SVD with det U = det V = 1."""
    U, S, Vt = np.linalg.svd(F)
    if np.linalg.det(U) < 0:
        U = -U
    if np.linalg.det(Vt) < 0:
        Vt = -Vt
    return U, Vt.T, S[1] / S[0]


def rank2_F(U0: Array, V0: Array, x: Array) -> Array:
    """Rank-2 F = U diag(1, x[6], 0) V^T with U, V rotated from U0, V0 by x[0:3], x[3:6]."""
    U = U0 @ Rotation.from_rotvec(x[0:3]).as_matrix()
    V = V0 @ Rotation.from_rotvec(x[3:6]).as_matrix()
    return U @ np.diag([1.0, x[6], 0.0]) @ V.T


def robust_covariance(jac: Array, resid: Array) -> Array:
    """Gauss-Newton covariance pinv(J^T J) sigma^2 of a least-squares fit, with sigma from the
    median absolute residual (1.4826 MAD about zero; NaN without residuals)."""
    sigma2 = (1.4826 * np.median(np.abs(resid))) ** 2 if len(resid) else np.nan
    sigma2 = max(sigma2, 1e-24)
    return np.linalg.pinv(jac.T @ jac) * sigma2


def _refine_held(F: Array, lam_a: float, lam_b: float, qa: Array, qb: Array, sa: float, sb: float, thr: float) -> dict:
    """`refine` with both lam held: 7 parameters of the rank-2 F."""
    U0, V0, s2 = rank2_params(F)

    def fun7(x):
        return sampson_distorted(rank2_F(U0, V0, x), lam_a, lam_b, qa, qb, sa, sb)

    res = least_squares(fun7, np.array([0, 0, 0, 0, 0, 0, s2], float), loss="soft_l1", f_scale=thr, method="trf",
                        x_scale="jac", max_nfev=200, bounds=([-np.inf] * 6 + [0.0], [np.inf] * 6 + [1.0]))
    Fr = rank2_F(U0, V0, res.x)
    return {"F": Fr / np.linalg.norm(Fr), "lam_a": float(lam_a), "lam_b": float(lam_b), "x": np.append(res.x, [lam_a, lam_b]),
            "U0": U0, "V0": V0, "jac": np.hstack([res.jac, np.zeros((len(res.fun), 2))]), "resid": res.fun}


def refine(F: Array, lam_a: float, lam_b: float, qa: Array, qb: Array, sa: float, sb: float, thr: float,
           lam_bounds: tuple[float, float] = (-np.inf, np.inf), fixed_lam: bool = False) -> dict:
    """Robust nonlinear refinement (soft-L1 on the distorted Sampson error, px) of a rank-2 F
    and both lam (bounded by lam_bounds; held when fixed_lam). Returns dict(F, lam_a, lam_b,
    x [9], U0, V0, jac [N x 9] (zero lam columns when held), resid)."""
    if fixed_lam:
        return _refine_held(F, lam_a, lam_b, qa, qb, sa, sb, thr)
    U0, V0, s2 = rank2_params(F)
    lo, hi = lam_bounds
    x0 = np.array([0, 0, 0, 0, 0, 0, s2, np.clip(lam_a, lo, hi), np.clip(lam_b, lo, hi)], float)
    bounds = ([-np.inf] * 6 + [0.0, lo, lo], [np.inf] * 6 + [1.0, hi, hi])

    def fun(x):
        return sampson_distorted(rank2_F(U0, V0, x), x[7], x[8], qa, qb, sa, sb)

    res = least_squares(fun, x0, loss="soft_l1", f_scale=thr, method="trf", x_scale="jac", max_nfev=200, bounds=bounds)
    Fr = rank2_F(U0, V0, res.x)
    return {"F": Fr / np.linalg.norm(Fr), "lam_a": float(res.x[7]), "lam_b": float(res.x[8]), "x": res.x, "U0": U0, "V0": V0, "jac": res.jac, "resid": res.fun}


def robust_cost(resid: Array, thr: float) -> float:
    """Soft-L1 cost (as the refinements) of Sampson residuals (px)."""
    return float(np.sum(2.0 * (np.sqrt(1.0 + (resid / thr) ** 2) - 1.0)))
