"""Focal lengths from F in scaled coordinates (principal points at the origin, see
webcam3d.calib.coords): both by Bougnoux's formula, or one given the other, with their
sensitivity to the refinement's noise and to the unknown principal points."""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from webcam3d.calib.refine import rank2_F, robust_covariance
from webcam3d.geometry import skew

Array = np.ndarray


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


def focal_given_other_slope(F: Array, f_known: float, known: str, h: float) -> float:
    """d f_other / d f_known of `focal_given_other` (central difference with step h)."""
    return (focal_given_other(F, f_known + h, known)[0] - focal_given_other(F, f_known - h, known)[0]) / (2 * h)


def propagated_std(ref: dict, focals) -> tuple[Array, Array]:
    """1-sigma of focals(x) [2] (scaled units), propagated from the refinement's Gauss-Newton
    covariance with a robust noise estimate. Returns (std [2], value [2])."""
    cov = robust_covariance(ref["jac"], ref["resid"])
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


def bougnoux_std(ref: dict) -> tuple[Array, Array]:
    """Bougnoux focals (scaled units) of a refinement (`refine`) and their 1-sigma:
    (std [2], f [2])."""

    def focals(x):
        f2 = np.array(bougnoux_f2(rank2_F(ref["U0"], ref["V0"], x)))
        return np.sqrt(np.where(f2 > 0, f2, np.nan))

    return propagated_std(ref, focals)


def shift_principal_points(F: Array, da: Array, db: Array) -> Array:
    """F (scaled coordinates, x_b^T F x_a = 0) in coordinates whose origins are moved by da, db
    (scaled units): q' = q - d, so F' = T_b^T F T_a with T = [[1, 0, d_x], [0, 1, d_y], [0, 0, 1]]."""
    Ta = np.array([[1, 0, da[0]], [0, 1, da[1]], [0, 0, 1.0]])
    Tb = np.array([[1, 0, db[0]], [0, 1, db[1]], [0, 0, 1.0]])
    Fs = Tb.T @ F @ Ta
    return Fs / np.linalg.norm(Fs)


def _directions(n_dir: int) -> Array:
    """n_dir unit vectors [n_dir x 2] evenly around the circle."""
    th = np.linspace(0, 2 * np.pi, n_dir, endpoint=False)
    return np.column_stack([np.cos(th), np.sin(th)])


def focal_pp_sensitivity(F: Array, ra: float, rb: float, n_dir: int = 8) -> float:
    """Largest relative change of a Bougnoux focal when the principal points move by ra, rb
    (scaled units) from the image centres in any of n_dir x n_dir directions; inf when f^2
    becomes <= 0 for some of them. F in scaled coordinates."""
    f2 = np.array(bougnoux_f2(F))
    if not (f2 > 0).all():
        return float("inf")
    f0 = np.sqrt(f2)
    u = _directions(n_dir)
    worst = 0.0
    for da in ra * u:
        for db in rb * u:
            g2 = np.array(bougnoux_f2(shift_principal_points(F, da, db)))
            if not (g2 > 0).all():
                return float("inf")
            worst = max(worst, float(np.max(np.abs(np.sqrt(g2) / f0 - 1.0))))
    return worst


def anchored_pp_sensitivity(F: Array, f_known: float, known: str, ra: float, rb: float, n_dir: int = 4) -> float:
    """Largest relative change of the other focal from F given f_known (scaled units) when the
    principal points move by ra, rb (scaled units) in n_dir x n_dir directions."""
    f0, _ = focal_given_other(F, f_known, known)
    if not np.isfinite(f0):
        return float("inf")
    u = _directions(n_dir)
    worst = 0.0
    for da in ra * u:
        for db in rb * u:
            f, _ = focal_given_other(shift_principal_points(F, da, db), f_known, known)
            worst = max(worst, abs(f / f0 - 1.0) if np.isfinite(f) else np.inf)
    return worst
