"""The division parameter that straightens line arcs (scaled coordinates, see
webcam3d.calib.coords). Under the division model a straight scene line images to a circle
lam*c*|q|^2 + a*x + b*y + c = 0, so one arc gives lam = d / c of its algebraic circle fit."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize_scalar

from webcam3d.calib.coords import lam_lower_bound
from webcam3d.calib.options import SingleViewConf
from webcam3d.geometry import undistort_normalized

Array = np.ndarray


@dataclass
class ArcSet:
    """Arcs packed for vectorised per-arc sums."""

    q: Array  # [P x 2] all points, scaled coordinates
    idx: Array  # [P] arc index
    n: int
    weight: Array  # [n] arc lengths (pixels)


def pack(arcs_q: list[Array], weights: Array) -> ArcSet:
    q = np.concatenate(arcs_q)
    idx = np.concatenate([np.full(len(a), i) for i, a in enumerate(arcs_q)])
    return ArcSet(q, idx, len(arcs_q), np.asarray(weights, float))


def arc_lines(A: ArcSet, lam: float) -> tuple[Array, Array]:
    """TLS line of every arc after undistortion with lam. Returns lines [n x 3] (unit normal,
    in undistorted scaled coordinates) and per-arc rms residual in distorted pixels / s."""
    w = 1.0 + lam * np.sum(A.q**2, 1)
    u = A.q / w[:, None]
    cnt = np.bincount(A.idx, minlength=A.n).astype(float)
    mx = np.bincount(A.idx, u[:, 0], A.n) / cnt
    my = np.bincount(A.idx, u[:, 1], A.n) / cnt
    dx, dy = u[:, 0] - mx[A.idx], u[:, 1] - my[A.idx]
    sxx = np.bincount(A.idx, dx * dx, A.n)
    sxy = np.bincount(A.idx, dx * dy, A.n)
    syy = np.bincount(A.idx, dy * dy, A.n)
    # normal = eigenvector of the smaller eigenvalue of [[sxx, sxy], [sxy, syy]]
    ang = 0.5 * np.arctan2(2 * sxy, sxx - syy)  # direction of the major axis
    nx, ny = -np.sin(ang), np.cos(ang)
    c = -(nx * mx + ny * my)
    lines = np.column_stack([nx, ny, c])
    # distorted Sampson distance of each point to the arc's circle: g / |grad_q g|
    g = nx[A.idx] * A.q[:, 0] + ny[A.idx] * A.q[:, 1] + c[A.idx] * w
    gxq = nx[A.idx] + 2 * c[A.idx] * lam * A.q[:, 0]
    gyq = ny[A.idx] + 2 * c[A.idx] * lam * A.q[:, 1]
    r = g / np.maximum(np.hypot(gxq, gyq), 1e-12)
    rms = np.sqrt(np.bincount(A.idx, r * r, A.n) / cnt)
    return lines, rms


def arc_lambda_candidates(arcs_q: list[Array]) -> Array:
    """lam of each arc's algebraic circle fit d|q|^2 + a x + b y + c = 0 (lam = d / c)."""
    out = np.full(len(arcs_q), np.nan)
    for i, q in enumerate(arcs_q):
        A = np.column_stack([np.sum(q**2, 1), q, np.ones(len(q))])
        _, _, Vt = np.linalg.svd(A, full_matrices=False)
        d, _a, _b, c = Vt[-1]
        if abs(c) > 1e-12:
            out[i] = d / c
    return out


def estimate_division(arcs_q: list[Array], weights: Array, scale: float, conf: SingleViewConf = SingleViewConf(),
                      r2max: float = 2.0) -> dict:
    """Robust lam from arcs (scaled coordinates): candidates from single arcs (RANSAC with a
    one-arc sample) and a grid, truncated-quadratic score over all arcs (each on at most
    conf.max_arc_points of its points), then a bounded 1-D refinement on the inlier arcs (all
    points). Returns dict(lam, inliers [n] bool, rms_px [n], informative)."""
    if len(arcs_q) == 0:
        raise ValueError("estimate_division: no arcs")
    A = pack(arcs_q, weights)
    thin = pack([_thin(a, conf.max_arc_points) for a in arcs_q], weights)
    tau = conf.line_rms_px / scale
    lo = lam_lower_bound(conf.lam_min, r2max)

    def cost(lam: float) -> float:
        _, rms = arc_lines(thin, lam)
        return float(np.sum(thin.weight * np.minimum(rms, tau) ** 2))

    cands = arc_lambda_candidates(arcs_q)
    cands = cands[np.isfinite(cands) & (cands >= lo) & (cands <= conf.lam_max)]
    if len(cands) > 300:
        cands = np.random.default_rng(conf.seed).choice(cands, 300, replace=False)
    grid = np.concatenate([np.linspace(lo, conf.lam_max, conf.lam_grid), cands, [0.0]])
    costs = np.array([cost(x) for x in grid])
    lam0 = float(grid[np.argmin(costs)])
    _, rms = arc_lines(A, lam0)
    inl = rms < tau
    step = (conf.lam_max - lo) / (conf.lam_grid - 1)

    def cost_inl(lam: float) -> float:
        _, r = arc_lines(A, lam)
        return float(np.sum(A.weight[inl] * r[inl] ** 2))

    if inl.sum() >= 2:
        res = minimize_scalar(cost_inl, bounds=(max(lo, lam0 - 2 * step), min(conf.lam_max, lam0 + 2 * step)),
                              method="bounded", options={"xatol": 1e-10})
        lam = float(res.x) if res.fun <= cost_inl(lam0) else lam0
    else:
        lam = lam0
    _, rms = arc_lines(A, lam)
    inl = rms < tau
    _, rms0 = arc_lines(A, 0.0)
    informative = inl & (rms0 >= tau)
    # curvature of the inlier cost -> 1-sigma of lam
    h = max(1e-6, 1e-3 * abs(lam))
    c0, cp, cm = cost_inl(lam), cost_inl(lam + h), cost_inl(lam - h)
    curv = (cp - 2 * c0 + cm) / h**2
    npts = max(int(np.sum(np.bincount(A.idx, minlength=A.n)[inl])) - int(inl.sum()) * 2, 1)
    sigma2 = c0 / max(float(np.sum(A.weight[inl])), 1e-12) if inl.any() else np.nan
    lam_std = float(np.sqrt(2 * sigma2 * np.sum(A.weight[inl]) / npts / curv)) if curv > 0 else float("inf")
    return {"lam": lam, "inliers": inl, "rms_px": rms * scale, "informative": informative, "lam_std": lam_std}


def _thin(a: Array, k: int) -> Array:
    """At most k points of a, evenly spaced through the array."""
    return a if len(a) <= k else a[np.linspace(0, len(a) - 1, k).astype(int)]


def merge_collinear(arcs_q: list[Array], lam: float, tol: float, angle_deg: float = 1.0) -> list[Array]:
    """Join arcs that lie on one straight line after undistortion with lam (scaled coordinates;
    tol: distance tolerance in scaled units). Longer arcs constrain lam much better."""
    n = len(arcs_q)
    if n < 2:
        return list(arcs_q)
    A = pack(arcs_q, np.array([len(a) for a in arcs_q], float))
    lines, rms = arc_lines(A, lam)
    u = undistort_normalized(A.q, lam)
    cnt = np.bincount(A.idx, minlength=n)
    mid = np.column_stack([np.bincount(A.idx, u[:, 0], n), np.bincount(A.idx, u[:, 1], n)]) / cnt[:, None]
    cos = np.abs(lines[:, :2] @ lines[:, :2].T)
    dist = np.abs(lines[:, :2] @ mid.T + lines[:, 2:3])  # [i, j]: distance of j's midpoint to line i
    close = (cos > np.cos(np.radians(angle_deg))) & (dist < tol) & (dist.T < tol)
    roots = _components(close)
    out = []
    for r in np.unique(roots):
        members = np.flatnonzero(roots == r)
        if len(members) == 1:
            out.append(arcs_q[members[0]])
            continue
        merged = np.concatenate([arcs_q[m] for m in members])
        _, mr = arc_lines(pack([merged], np.ones(1)), lam)
        if mr[0] < tol:
            out.append(merged)
        else:
            out.extend(arcs_q[m] for m in members)
    return out


def _components(close: Array) -> Array:
    """Root [n] of each node's connected component under the symmetric relation close [n x n]
    (union-find, pairs in row-major order of the upper triangle)."""
    n = len(close)
    parent = np.arange(n)

    def find(i):
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, j in zip(*np.nonzero(np.triu(close, 1))):
        ri, rj = find(i), find(j)
        if ri != rj:
            parent[rj] = ri
    return np.array([find(i) for i in range(n)])
