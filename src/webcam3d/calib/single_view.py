"""Single-view self-calibration from straight scene lines (after Lochman et al. 2021, in spirit):
edge chains -> circular arcs -> division parameter that straightens them -> vanishing points ->
focal length from orthogonal vanishing directions (principal point at the image centre).

Coordinates (as in two_view): distortion centre c = image centre, scale s = max(w, h) / 2,
q = (p - c) / s, undistorted (q, 1 + lam |q|^2). Under the division model a straight scene line
images to a circle  lam*c*|q|^2 + a*x + b*y + c = 0,  so one arc gives lam = d / c of its
algebraic circle fit. SIMPLE_DIVISION k = lam * (f / s)^2, k_pix = lam / s^2.

Orthogonal vanishing points v1, v2 (homogeneous, scaled coordinates, principal point at the
origin) give f~^2 = -(x1 x2 + y1 y2) / (w1 w2), f = f~ * s.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass

import cv2
import numpy as np
from scipy.optimize import minimize_scalar

from webcam3d.calib.two_view import centre_scale
from webcam3d.camera import distort_normalized

Array = np.ndarray
log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SingleViewConf:
    """Options of `calibrate_single_view` (defaults in config/config.yaml, section calibration)."""

    canny_low: float = 40.0
    canny_high: float = 120.0
    blur_sigma: float = 1.2
    orientation_bins: int = 8  # tangent-angle bins for edge-chain splitting (two offset sets)
    min_arc_px: float = 40.0  # arcs with fewer edge pixels are dropped (scaled with image size / 1000)
    trim_px: float = 4.0  # pixels dropped at both ends of each chain
    bridge_px: int = 0  # gaps up to about 2 * bridge_px pixels inside a chain are bridged (0: off)
    max_arc_rms_px: float = 0.8  # arc must be a clean circle in the distorted image
    line_rms_px: float = 1.0  # arc counts as straightened when its rms residual is below this
    lam_min: float = -0.7
    lam_max: float = 0.5
    lam_grid: int = 121
    min_arcs: int = 8
    vp_angle_deg: float = 1.5  # line-to-vanishing-point consistency
    vp_hypotheses: int = 600
    vp_max: int = 5
    vp_min_lines: int = 5
    ortho_tol_deg: float = 4.0  # third VP must be this close to orthogonal to the other two
    f_min_scaled: float = 0.25  # plausible focal range in units of s (FOV about 150 .. 19 deg)
    f_max_scaled: float = 6.0
    max_rel_focal_std: float = 0.04  # focal 1-sigma (VPs and principal point) / focal above this -> unreliable
    pp_radius_frac: float = 0.01  # plausible principal-point error (fraction of the long side, as two_view), part of the 1-sigma
    max_triplet_sigma: float = 2.5  # orthogonal triplet: pairwise focals further apart (in 1-sigma, ~99 %) -> unreliable
    seed: int = 0


# ---------------------------------------------------------------- edge chains / arcs
def detect_arcs(gray: Array, conf: SingleViewConf = SingleViewConf()) -> list[Array]:
    """Edge chains of slowly turning tangent, each a clean circular arc in the distorted image.

    gray: [H x W] uint8. Returns a list of [M_i x 2] arrays of pixel coordinates (COLMAP
    convention, pixel centres at +0.5)."""
    if gray.ndim != 2:
        raise ValueError(f"detect_arcs: expected a grey image [H x W], got shape {gray.shape}")
    h, w = gray.shape
    size = max(w, h) / 1000.0
    g = cv2.GaussianBlur(gray, (0, 0), conf.blur_sigma) if conf.blur_sigma > 0 else gray
    edges = cv2.Canny(g, conf.canny_low, conf.canny_high, L2gradient=True) > 0
    gx = cv2.Sobel(g.astype(np.float32), cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g.astype(np.float32), cv2.CV_32F, 0, 1, ksize=3)
    theta = np.mod(np.arctan2(gy, gx), np.pi)  # edge normal angle in [0, pi)
    nb = conf.orientation_bins
    min_px = max(15, int(conf.min_arc_px * max(size, 0.5)))
    sets = []
    for off in (0.0, 0.5):
        lab = np.zeros((h, w), np.int32)
        binned = np.floor(theta / np.pi * nb + off).astype(int) % nb
        comps = []
        for b in range(nb):
            m = (edges & (binned == b)).astype(np.uint8)
            if conf.bridge_px > 0:  # bridge small gaps (junctions) along a chain, label only edge pixels
                k = 2 * int(conf.bridge_px) + 1
                mc = cv2.morphologyEx(m, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
                n, lb, stats, _ = cv2.connectedComponentsWithStats(mc, connectivity=8)
                lb = lb * m
            else:
                n, lb, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
            big = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= min_px)
            big = big[big > 0]
            if len(big) == 0:
                continue
            remap = np.zeros(n, np.int32)
            remap[big] = np.arange(len(comps) + 1, len(comps) + 1 + len(big))
            sel = remap[lb]
            lab = np.where(sel > 0, sel, lab)
            comps.extend([None] * len(big))
        ys, xs = np.nonzero(lab)
        ids = lab[ys, xs] - 1
        order = np.argsort(ids, kind="stable")
        ids, xs, ys = ids[order], xs[order], ys[order]
        cuts = np.flatnonzero(np.diff(ids)) + 1
        pts = np.split(_subpixel(xs, ys, gx, gy), cuts)
        sets.append((lab, pts))
    # de-duplicate between the two offset quantisations: keep the larger of overlapping chains
    (labA, ptsA), (labB, ptsB) = sets
    keepA = np.ones(len(ptsA), bool)
    keepB = np.ones(len(ptsB), bool)
    for j, p in enumerate(ptsB):
        ij = (p - 0.5).astype(int)
        ids = labA[ij[:, 1], ij[:, 0]]
        ids = ids[ids > 0] - 1
        if len(ids) == 0:
            continue
        i = np.bincount(ids).argmax()
        if np.sum(ids == i) > 0.5 * min(len(p), len(ptsA[i])):
            if len(ptsA[i]) >= len(p):
                keepB[j] = False
            else:
                keepA[i] = False
    arcs = [p for p, k in zip(ptsA, keepA) if k] + [p for p, k in zip(ptsB, keepB) if k]
    out = []
    for p in arcs:
        if len(p) < min_px:
            continue
        # trim the chain ends (junctions and corners bend the edge there)
        m = p.mean(0)
        t = (p - m) @ np.linalg.svd(p - m, full_matrices=False)[2][0]
        p = p[(t > t.min() + conf.trim_px) & (t < t.max() - conf.trim_px)]
        if len(p) < min_px:
            continue
        rms, extent = _circle_rms(p)
        if rms <= conf.max_arc_rms_px and extent >= 0.8 * min_px:
            out.append(p)
    return out


def _subpixel(xs: Array, ys: Array, gx: Array, gy: Array) -> Array:
    """Edge pixels moved along the gradient to the parabolic peak of the gradient magnitude.
    Returns [N x 2] pixel coordinates (COLMAP convention)."""
    mag = np.hypot(gx, gy).astype(np.float32)
    g0 = mag[ys, xs]
    nx = gx[ys, xs] / np.maximum(g0, 1e-6)
    ny = gy[ys, xs] / np.maximum(g0, 1e-6)

    def sample(dx, dy):
        # cv2.remap needs maps below 32767 per side: lay the N samples out as [ceil(N/1024) x 1024]
        n = len(xs)
        cols = 1024
        rows = (n + cols - 1) // cols
        mx = np.zeros(rows * cols, np.float32)
        my = np.zeros(rows * cols, np.float32)
        mx[:n], my[:n] = xs + dx, ys + dy
        out = cv2.remap(mag, mx.reshape(rows, cols), my.reshape(rows, cols), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return out.ravel()[:n]

    if len(xs) == 0:
        return np.zeros((0, 2))
    gm, gp = sample(-nx, -ny), sample(nx, ny)
    den = gm - 2 * g0 + gp
    off = np.where(den < -1e-6, 0.5 * (gm - gp) / np.where(den < -1e-6, den, -1.0), 0.0)
    off = np.clip(off, -0.5, 0.5)
    return np.column_stack([xs + off * nx, ys + off * ny]) + 0.5


def _circle_rms(p: Array) -> tuple[float, float]:
    """RMS geometric residual (px) of an algebraic circle/line fit, and the chain's extent (px)."""
    m = p.mean(0)
    sc = max(np.abs(p - m).max(), 1e-9)
    q = (p - m) / sc
    A = np.column_stack([np.sum(q**2, 1), q, np.ones(len(q))])
    _, _, Vt = np.linalg.svd(A, full_matrices=False)
    d, a, b, c = Vt[-1]
    g = A @ Vt[-1]
    grad = np.hypot(2 * d * q[:, 0] + a, 2 * d * q[:, 1] + b)
    r = g / np.maximum(grad, 1e-12) * sc
    extent = float(np.ptp(p @ np.linalg.svd(p - m, full_matrices=False)[2][0]))
    return float(np.sqrt(np.mean(r**2))), extent


# ---------------------------------------------------------------- division parameter from arcs
@dataclass
class _ArcSet:
    q: Array  # [P x 2] all points, scaled coordinates
    idx: Array  # [P] arc index
    n: int
    weight: Array  # [n] arc lengths (pixels)


def _pack(arcs_q: list[Array], weights: Array) -> _ArcSet:
    q = np.concatenate(arcs_q)
    idx = np.concatenate([np.full(len(a), i) for i, a in enumerate(arcs_q)])
    return _ArcSet(q, idx, len(arcs_q), np.asarray(weights, float))


def _arc_lines(A: _ArcSet, lam: float) -> tuple[Array, Array]:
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
    one-arc sample) and a grid, truncated-quadratic score over all arcs, then a bounded 1-D
    refinement on the inlier arcs. Returns dict(lam, inliers [n] bool, rms_px [n], informative)."""
    if len(arcs_q) == 0:
        raise ValueError("estimate_division: no arcs")
    A = _pack(arcs_q, weights)
    tau = conf.line_rms_px / scale
    lo = max(conf.lam_min, -0.9 / r2max)

    def cost(lam: float) -> float:
        _, rms = _arc_lines(A, lam)
        return float(np.sum(A.weight * np.minimum(rms, tau) ** 2))

    cands = arc_lambda_candidates(arcs_q)
    cands = cands[np.isfinite(cands) & (cands >= lo) & (cands <= conf.lam_max)]
    if len(cands) > 300:
        cands = np.random.default_rng(conf.seed).choice(cands, 300, replace=False)
    grid = np.concatenate([np.linspace(lo, conf.lam_max, conf.lam_grid), cands, [0.0]])
    costs = np.array([cost(x) for x in grid])
    lam0 = float(grid[np.argmin(costs)])
    _, rms = _arc_lines(A, lam0)
    inl = rms < tau
    step = (conf.lam_max - lo) / (conf.lam_grid - 1)

    def cost_inl(lam: float) -> float:
        _, r = _arc_lines(A, lam)
        return float(np.sum(A.weight[inl] * r[inl] ** 2))

    if inl.sum() >= 2:
        res = minimize_scalar(cost_inl, bounds=(max(lo, lam0 - 2 * step), min(conf.lam_max, lam0 + 2 * step)),
                              method="bounded", options={"xatol": 1e-10})
        lam = float(res.x) if res.fun <= cost_inl(lam0) else lam0
    else:
        lam = lam0
    _, rms = _arc_lines(A, lam)
    inl = rms < tau
    _, rms0 = _arc_lines(A, 0.0)
    informative = inl & (rms0 >= tau)
    # curvature of the inlier cost -> 1-sigma of lam
    h = max(1e-6, 1e-3 * abs(lam))
    c0, cp, cm = cost_inl(lam), cost_inl(lam + h), cost_inl(lam - h)
    curv = (cp - 2 * c0 + cm) / h**2
    npts = max(int(np.sum(np.bincount(A.idx, minlength=A.n)[inl])) - int(inl.sum()) * 2, 1)
    sigma2 = c0 / max(float(np.sum(A.weight[inl])), 1e-12) if inl.any() else np.nan
    lam_std = float(np.sqrt(2 * sigma2 * np.sum(A.weight[inl]) / npts / curv)) if curv > 0 else float("inf")
    return {"lam": lam, "inliers": inl, "rms_px": rms * scale, "informative": informative, "lam_std": lam_std}


def merge_collinear(arcs_q: list[Array], lam: float, tol: float, angle_deg: float = 1.0) -> list[Array]:
    """Join arcs that lie on one straight line after undistortion with lam (scaled coordinates;
    tol: distance tolerance in scaled units). Longer arcs constrain lam much better."""
    n = len(arcs_q)
    if n < 2:
        return list(arcs_q)
    A = _pack(arcs_q, np.array([len(a) for a in arcs_q], float))
    lines, rms = _arc_lines(A, lam)
    u = A.q / (1.0 + lam * np.sum(A.q**2, 1))[:, None]
    cnt = np.bincount(A.idx, minlength=n)
    mid = np.column_stack([np.bincount(A.idx, u[:, 0], n), np.bincount(A.idx, u[:, 1], n)]) / cnt[:, None]
    cos = np.abs(lines[:, :2] @ lines[:, :2].T)
    dist = np.abs(lines[:, :2] @ mid.T + lines[:, 2:3])  # [i, j]: distance of j's midpoint to line i
    close = (cos > np.cos(np.radians(angle_deg))) & (dist < tol) & (dist.T < tol)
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
    roots = np.array([find(i) for i in range(n)])
    out = []
    for r in np.unique(roots):
        members = np.flatnonzero(roots == r)
        if len(members) == 1:
            out.append(arcs_q[members[0]])
            continue
        merged = np.concatenate([arcs_q[m] for m in members])
        _, mr = _arc_lines(_pack([merged], np.ones(1)), lam)
        if mr[0] < tol:
            out.append(merged)
        else:
            out.extend(arcs_q[m] for m in members)
    return out


# ---------------------------------------------------------------- vanishing points
def _line_segments(A: _ArcSet, lam: float, sel: Array) -> tuple[Array, Array, Array]:
    """Lines [n x 3] (unit normal), midpoints [n x 2] and lengths [n] of selected arcs,
    in undistorted scaled coordinates."""
    lines, _ = _arc_lines(A, lam)
    u = A.q / (1.0 + lam * np.sum(A.q**2, 1))[:, None]
    mids, lens = [], []
    for i in np.flatnonzero(sel):
        ui = u[A.idx == i]
        d = np.array([-lines[i, 1], lines[i, 0]])
        t = ui @ d
        mids.append(ui.mean(0))
        lens.append(np.ptp(t))
    return lines[sel], np.array(mids).reshape(-1, 2), np.array(lens)


def _vp_consistency(v: Array, lines: Array, mids: Array) -> Array:
    """Angle (deg) between each line and the line from its midpoint to VP v ([M x 3] or [3])."""
    v = np.atleast_2d(v)
    m = np.column_stack([mids, np.ones(len(mids))])
    # line through midpoint and v: m x v; compare its normal with the line's normal
    lv = np.cross(m[None, :, :], v[:, None, :])  # [M x n x 3]
    nrm = np.linalg.norm(lv[..., :2], axis=-1)
    cosang = np.abs(lv[..., 0] * lines[None, :, 0] + lv[..., 1] * lines[None, :, 1]) / np.maximum(nrm, 1e-15)
    ang = np.degrees(np.arccos(np.clip(cosang, 0, 1)))
    return np.where(nrm > 1e-15, ang, 0.0)


def detect_vanishing_points(lines: Array, mids: Array, lens: Array, conf: SingleViewConf = SingleViewConf()) -> list[dict]:
    """Sequential RANSAC on pairwise line intersections, weighted by length.

    lines [n x 3] (unit normals), mids [n x 2], lens [n] in undistorted scaled coordinates.
    Returns a list of dict(v [3] unit homogeneous, lines (indices), support (summed length),
    cov [3 x 3] of v on its tangent plane)."""
    rng = np.random.default_rng(conf.seed)
    free = np.ones(len(lines), bool)
    vps = []
    for _ in range(conf.vp_max):
        idx = np.flatnonzero(free)
        if len(idx) < conf.vp_min_lines:
            break
        p = lens[idx] / lens[idx].sum()
        pairs = np.array([rng.choice(idx, 2, replace=False, p=p) for _ in range(conf.vp_hypotheses)])
        v = np.cross(lines[pairs[:, 0]], lines[pairs[:, 1]])
        nv = np.linalg.norm(v, axis=1)
        v = v[nv > 1e-12] / nv[nv > 1e-12, None]
        if len(v) == 0:
            break
        ang = _vp_consistency(v, lines[idx], mids[idx])
        score = ((ang < conf.vp_angle_deg) * lens[idx][None]).sum(1)
        best = v[np.argmax(score)]
        for _it in range(3):  # refine on inliers: min sum len (l . v)^2 with unit lines
            inl = idx[_vp_consistency(best, lines[idx], mids[idx])[0] < conf.vp_angle_deg]
            if len(inl) < 2:
                break
            L = lines[inl] / np.linalg.norm(lines[inl], axis=1, keepdims=True)
            H = (L * lens[inl, None]).T @ L
            evals, evecs = np.linalg.eigh(H)
            best = evecs[:, 0] * np.sign(evecs[2, 0] if abs(evecs[2, 0]) > 1e-12 else 1.0)
        inl = idx[_vp_consistency(best, lines[idx], mids[idx])[0] < conf.vp_angle_deg]
        if len(inl) < conf.vp_min_lines:
            break
        L = lines[inl] / np.linalg.norm(lines[inl], axis=1, keepdims=True)
        H = (L * lens[inl, None]).T @ L
        evals, evecs = np.linalg.eigh(H)
        sigma2 = evals[0] / max(lens[inl].sum() * (len(inl) - 2) / len(inl), 1e-12)
        cov = sum(sigma2 / max(evals[k], 1e-300) * np.outer(evecs[:, k], evecs[:, k]) for k in (1, 2))
        vps.append({"v": best, "lines": inl, "support": float(lens[inl].sum()), "cov": cov})
        free[inl] = False
    return vps


def focal_from_vps(v1: Array, v2: Array) -> float:
    """f~ (scaled units) from two orthogonal vanishing points (homogeneous, principal point at
    the origin); NaN when not real (f~^2 <= 0) or a VP is at infinity."""
    den = v1[2] * v2[2]
    if abs(den) < 1e-12:
        return float("nan")
    f2 = -(v1[0] * v2[0] + v1[1] * v2[1]) / den
    return float(np.sqrt(f2)) if f2 > 0 else float("nan")


def _focal_std(a: dict, b: dict) -> float:
    """1-sigma of f~ from the VPs' covariances (finite differences on their tangent planes)."""
    f0 = focal_from_vps(a["v"], b["v"])
    var = 0.0
    for vp, other, first in ((a, b, True), (b, a, False)):
        evals, evecs = np.linalg.eigh(vp["cov"])
        for k in range(3):
            if evals[k] <= 0:
                continue
            d = evecs[:, k] * np.sqrt(evals[k])
            vv = vp["v"] + d
            f1 = focal_from_vps(vv, other["v"]) if first else focal_from_vps(other["v"], vv)
            if not np.isfinite(f1):
                return float("inf")
            var += (f1 - f0) ** 2
    return float(np.sqrt(var))


def _ray(v: Array, f: float) -> Array:
    r = np.array([v[0] / f, v[1] / f, v[2]])
    return r / np.linalg.norm(r)


def triplet_focal_spread(vps: list[dict], pair: tuple[int, int], third: int) -> float:
    """Relative spread (max - min) / min of the pairwise focals of an orthogonal triplet
    (principal point at the centre): zero for three exactly orthogonal directions; large when a
    VP is wrong or the principal point is far from the centre. Pairs with a VP at infinity give
    no focal and are left out; NaN when fewer than two pairs give one."""
    i, j = pair
    f = np.array([focal_from_vps(vps[a]["v"], vps[b]["v"]) for a, b in ((i, j), (i, third), (j, third))])
    f = f[np.isfinite(f)]
    return float((f.max() - f.min()) / f.min()) if len(f) >= 2 else float("nan")


def triplet_inconsistency(vps: list[dict], pair: tuple[int, int], third: int) -> float:
    """Largest difference between two pairwise focals of an orthogonal triplet in units of its
    1-sigma (from the VPs' covariances, `_focal_std`), principal point at the centre. Above ~3:
    the three directions are not mutually orthogonal with that principal point (a VP is wrong or
    the principal point is off). Pairs with a VP at infinity are left out; NaN when fewer than
    two pairs give a focal."""
    i, j = pair
    fs = []
    for a, b in ((i, j), (i, third), (j, third)):
        f = focal_from_vps(vps[a]["v"], vps[b]["v"])
        if np.isfinite(f):
            fs.append((f, _focal_std(vps[a], vps[b])))
    if len(fs) < 2:
        return float("nan")
    return float(max(abs(f1 - f2) / max(np.hypot(s1, s2), 1e-12) for k, (f1, s1) in enumerate(fs) for f2, s2 in fs[k + 1:]))


def focal_pp_sensitivity_vp(v1: Array, v2: Array, r: float, n_dir: int = 8) -> float:
    """Largest relative focal change from the VP pair v1, v2 (scaled coordinates) when the
    principal point moves by r (scaled units) from the centre in n_dir directions."""
    def f_at(d):
        a, b = v1[:2] / v1[2] - d, v2[:2] / v2[2] - d
        f2 = -float(a @ b)
        return np.sqrt(f2) if f2 > 0 else np.nan

    if abs(v1[2]) < 1e-12 or abs(v2[2]) < 1e-12:
        return float("inf")
    f0 = f_at(np.zeros(2))
    th = np.linspace(0, 2 * np.pi, n_dir, endpoint=False)
    ch = [f_at(r * np.array([np.cos(t), np.sin(t)])) for t in th]
    return float(max(abs(c / f0 - 1.0) if np.isfinite(c) else np.inf for c in ch))


def choose_manhattan(vps: list[dict], conf: SingleViewConf = SingleViewConf()) -> dict | None:
    """Best orthogonal pair (and third VP when one is consistent) among detected VPs.
    Returns dict(f_scaled, f_std, pair, third, support) or None."""
    best = None
    for i in range(len(vps)):
        for j in range(i + 1, len(vps)):
            f = focal_from_vps(vps[i]["v"], vps[j]["v"])
            if not (np.isfinite(f) and conf.f_min_scaled <= f <= conf.f_max_scaled):
                continue
            std = _focal_std(vps[i], vps[j])
            n3 = np.cross(_ray(vps[i]["v"], f), _ray(vps[j]["v"], f))
            third, ang3 = None, 90.0
            for k in range(len(vps)):
                if k in (i, j):
                    continue
                a = np.degrees(np.arccos(min(1.0, abs(float(n3 @ _ray(vps[k]["v"], f))) / np.linalg.norm(n3))))
                if a < conf.ortho_tol_deg and a < ang3:
                    third, ang3 = k, a
            support = vps[i]["support"] + vps[j]["support"] + (vps[third]["support"] if third is not None else 0)
            score = support * (1.0 if third is not None else 0.7) / (1.0 + (std / f) / conf.max_rel_focal_std)
            if best is None or score > best["score"]:
                best = {"f_scaled": f, "f_std": std, "pair": (i, j), "third": third, "third_angle_deg": ang3,
                        "support": support, "score": score}
    return best


# ---------------------------------------------------------------- the whole thing
def calibrate_from_arcs(arcs: list[Array], width: int, height: int, conf: SingleViewConf = SingleViewConf()) -> dict:
    """Division parameter, vanishing points and focal length from arcs [M_i x 2] (distorted px)."""
    t0 = time.perf_counter()
    c, s = centre_scale(width, height)
    rec: dict = {"width": width, "height": height, "cx": c[0], "cy": c[1], "scale": s, "f": np.nan,
                 "k": np.nan, "k_pix": np.nan, "lam": np.nan, "lam_std": np.nan, "params": None,
                 "n_arcs": len(arcs), "n_arcs_straight": 0, "n_arcs_informative": 0, "n_lines": 0,
                 "n_vps": 0, "vps": [], "manhattan": None, "f_std": np.nan, "confidence": 0.0,
                 "conf": asdict(conf)}

    def done(status: str, reason: str) -> dict:
        rec["status"], rec["reason"], rec["seconds"] = status, reason, time.perf_counter() - t0
        log.info("single-view calibration: %s (%s) in %.2f s", status, reason, rec["seconds"])
        return rec

    if len(arcs) < conf.min_arcs:
        return done("failed", f"too few line arcs ({len(arcs)} < {conf.min_arcs}): no usable line structure")
    arcs_q = [(np.asarray(a, float) - c) / s for a in arcs]
    weights = np.array([len(a) for a in arcs], float)
    r2max = float(np.sum((np.array([width, height]) / 2 / s) ** 2))
    d = estimate_division(arcs_q, weights, s, conf, r2max)
    for _ in range(2):  # join collinear pieces, re-estimate with the longer arcs
        arcs_q = merge_collinear(arcs_q, d["lam"], conf.line_rms_px / s)
        weights = np.array([len(a) for a in arcs_q], float)
        d = estimate_division(arcs_q, weights, s, conf, r2max)
    rec["n_arcs_merged"] = len(arcs_q)
    lam, inl = d["lam"], d["inliers"]
    rec.update(lam=lam, lam_std=d["lam_std"], k_pix=lam / s**2, n_arcs_straight=int(inl.sum()),
               n_arcs_informative=int(d["informative"].sum()))
    if inl.sum() < conf.min_arcs:
        return done("failed", f"only {int(inl.sum())} arcs are straight under one distortion: no usable line structure")
    A = _pack(arcs_q, weights)
    lines, mids, lens = _line_segments(A, lam, inl)
    vps = detect_vanishing_points(lines, mids, lens, conf)
    rec["n_vps"] = len(vps)
    rec["vps"] = [{"v": vp["v"], "n_lines": len(vp["lines"]), "support": vp["support"]} for vp in vps]
    m = choose_manhattan(vps, conf)
    if m is None:
        return done("failed", f"no usable Manhattan structure: {len(vps)} vanishing points, no orthogonal pair "
                    "with a plausible focal length (distortion estimate kept)")
    # 1-sigma: the VPs' line residuals and the principal point, which the focal assumes at the
    # image centre (WILDTRACK's are 1-9 % of the long side off it; the default 1 % is two_view's): the focal change for a
    # plausible principal-point error (pp_radius_frac of the long side, worst direction).
    # A third VP must agree with the pair (pairwise focals within max_triplet_sigma), else the
    # evidence contradicts itself (a VP is wrong or the principal point is off; which one is not
    # known) and the result is unreliable; a consistent triplet gives three focal measurements,
    # and the one of the pair with the smallest 1-sigma is reported.
    r_pp = conf.pp_radius_frac * max(width, height) / s
    manh = {"pair": m["pair"], "third": m["third"], "third_angle_deg": m["third_angle_deg"]}
    spread = triplet_focal_spread(vps, m["pair"], m["third"]) if m["third"] is not None else float("nan")
    incons = triplet_inconsistency(vps, m["pair"], m["third"]) if m["third"] is not None else float("nan")
    inconsistent = ""
    if np.isfinite(incons) and incons > conf.max_triplet_sigma:
        i, j, k3 = m["pair"][0], m["pair"][1], m["third"]
        fs = [focal_from_vps(vps[a]["v"], vps[b]["v"]) * s for a, b in ((i, j), (i, k3), (j, k3))]
        inconsistent = (f"orthogonal triplet inconsistent: its pairwise focal lengths "
                        f"{', '.join('-' if not np.isfinite(x) else f'{x:.0f}' for x in fs)} px disagree by {incons:.1f} sigma "
                        "(a vanishing point is wrong or the principal point is far from the centre)")

    def pair_rel(i: int, j: int) -> tuple[float, float, float, float]:
        fij = focal_from_vps(vps[i]["v"], vps[j]["v"])
        if not np.isfinite(fij):
            return np.inf, np.nan, np.inf, np.inf
        sd = _focal_std(vps[i], vps[j]) / fij
        pp = focal_pp_sensitivity_vp(vps[i]["v"], vps[j]["v"], r_pp)
        return float(np.hypot(sd, pp)), fij, sd, pp

    pairs = [m["pair"]] if m["third"] is None else [m["pair"], (m["pair"][0], m["third"]), (m["pair"][1], m["third"])]
    best = min(pairs, key=lambda ij: pair_rel(*ij)[0])
    rel, f_sc, rel_vp, pp_sens = pair_rel(*best)
    if tuple(best) != tuple(m["pair"]):
        k3 = ({*m["pair"], m["third"]} - set(best)).pop()
        manh["pair"], manh["third"] = tuple(best), k3
    rec["manhattan"] = manh
    rec["focal_pp_sensitivity"], rec["triplet_focal_spread"], rec["triplet_inconsistency_sigma"] = pp_sens, spread, incons
    f = f_sc * s
    rec["f"], rec["f_std_vp"], rec["f_std"] = f, rel_vp * f, rel * f
    rec["k"] = lam * f_sc**2
    rec["params"] = [f, c[0], c[1], rec["k"]]
    used = [*manh["pair"]] + ([manh["third"]] if manh["third"] is not None else [])
    rec["n_lines"] = int(sum(len(vps[i]["lines"]) for i in used))
    frac = m["support"] / max(float(lens.sum()), 1e-12)
    rec["confidence"] = float(np.clip(frac * (1.0 if m["third"] is not None else 0.6) / (1 + rel / conf.max_rel_focal_std), 0, 1))
    if inconsistent:
        return done("unreliable", inconsistent)
    if rel > conf.max_rel_focal_std:
        return done("unreliable", f"focal from vanishing points unstable (relative 1-sigma {rel:.3f} > {conf.max_rel_focal_std}: "
                    f"{rel_vp:.3f} from the lines, {pp_sens:.3f} from a principal-point error of "
                    f"{100 * conf.pp_radius_frac:.0f} % of the image size)")
    kind = "orthogonal triplet" if m["third"] is not None else "orthogonal pair only"
    return done("ok", f"{kind}, {rec['n_lines']} lines, {rec['n_arcs_straight']} straight lines from {len(arcs)} arcs")


def calibrate_single_view(image: Array, conf: SingleViewConf = SingleViewConf()) -> dict:
    """Single-view calibration of a background image ([H x W] grey or [H x W x 3] BGR uint8)."""
    t0 = time.perf_counter()
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    arcs = detect_arcs(gray, conf)
    rec = calibrate_from_arcs(arcs, gray.shape[1], gray.shape[0], conf)
    rec["seconds"] = time.perf_counter() - t0
    return rec


def undistort_image(image: Array, lam: float, out_scale: float | None = None) -> Array:
    """Undistorted image (same size, principal point at the centre) of a division-model image.

    lam in scaled coordinates (s = max(w, h) / 2); out_scale (px per scaled unit) sets the
    zoom of the pinhole output; the default keeps the full long-side extent at the image's
    middle line visible (s * (1 + lam) for barrel distortion, s otherwise). Pixels without a
    preimage are black."""
    h, w = image.shape[:2]
    c, s = centre_scale(w, h)
    o = (s * (1.0 + lam) if lam < 0 else s) if out_scale is None else out_scale
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    qu = np.column_stack([(u.ravel() - c[0]) / o, (v.ravel() - c[1]) / o])
    qd = distort_normalized(qu, lam)
    pd = qd * s + c - 0.5  # cv2.remap samples at integer pixel centres
    mx = pd[:, 0].reshape(h, w).astype(np.float32)
    my = pd[:, 1].reshape(h, w).astype(np.float32)
    mx[~np.isfinite(mx)] = -1
    my[~np.isfinite(my)] = -1
    return cv2.remap(image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
