"""Vanishing points of straightened line arcs and the focal length from orthogonal ones
(scaled coordinates, see webcam3d.calib.coords; principal point at the image centre).

Orthogonal vanishing points v1, v2 (homogeneous, principal point at the origin) give
f~^2 = -(x1 x2 + y1 y2) / (w1 w2), f = f~ * s.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize_scalar

from webcam3d.calib.arc_distortion import ArcSet, arc_lines
from webcam3d.calib.options import SingleViewConf
from webcam3d.geometry import undistort_normalized

Array = np.ndarray


def line_segments(A: ArcSet, lam: float, sel: Array) -> tuple[Array, Array, Array]:
    """Lines [n x 3] (unit normal), midpoints [n x 2] and lengths [n] of selected arcs,
    in undistorted scaled coordinates."""
    lines, _ = arc_lines(A, lam)
    u = undistort_normalized(A.q, lam)
    mids, lens = [], []
    for i in np.flatnonzero(sel):
        ui = u[A.idx == i]
        d = np.array([-lines[i, 1], lines[i, 0]])
        t = ui @ d
        mids.append(ui.mean(0))
        lens.append(np.ptp(t))
    return lines[sel], np.array(mids).reshape(-1, 2), np.array(lens)


def vp_consistency(v: Array, lines: Array, mids: Array) -> Array:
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
        ang = vp_consistency(v, lines[idx], mids[idx])
        score = ((ang < conf.vp_angle_deg) * lens[idx][None]).sum(1)
        best = v[np.argmax(score)]
        for _it in range(3):  # refine on inliers: min sum len (l . v)^2 with unit lines
            inl = idx[vp_consistency(best, lines[idx], mids[idx])[0] < conf.vp_angle_deg]
            if len(inl) < 2:
                break
            L = lines[inl] / np.linalg.norm(lines[inl], axis=1, keepdims=True)
            H = (L * lens[inl, None]).T @ L
            evals, evecs = np.linalg.eigh(H)
            best = evecs[:, 0] * np.sign(evecs[2, 0] if abs(evecs[2, 0]) > 1e-12 else 1.0)
        inl = idx[vp_consistency(best, lines[idx], mids[idx])[0] < conf.vp_angle_deg]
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


def refine_distortion(A: ArcSet, members: list[Array], lam0: float, window: float, bounds: tuple[float, float]) -> float:
    """lam (within window of lam0 and inside bounds) minimising the squared distances of the
    undistorted points of arcs A: an arc of a vanishing point (members: arc indices per VP) to
    the line through its centroid and the VP (re-estimated for each lam), any other arc to its
    own line. Lines that must both straighten and converge fix lam better than straightness alone."""

    def cost(lam: float) -> float:
        lines, _ = arc_lines(A, lam)
        u = undistort_normalized(A.q, lam)
        cnt = np.bincount(A.idx, minlength=A.n).astype(float)
        mid = np.column_stack([np.bincount(A.idx, u[:, 0], A.n), np.bincount(A.idx, u[:, 1], A.n), cnt]) / cnt[:, None]
        for mem in members:
            v = np.linalg.eigh((lines[mem] * A.weight[mem, None]).T @ lines[mem])[1][:, 0]
            lv = np.cross(mid[mem], v)
            lines[mem] = lv / np.maximum(np.linalg.norm(lv[:, :2], axis=1, keepdims=True), 1e-15)
        r = lines[A.idx, 0] * u[:, 0] + lines[A.idx, 1] * u[:, 1] + lines[A.idx, 2]
        return float(np.sum(r * r))

    lo, hi = max(bounds[0], lam0 - window), min(bounds[1], lam0 + window)
    res = minimize_scalar(cost, bounds=(lo, hi), method="bounded", options={"xatol": 1e-7})
    return float(res.x) if res.fun < cost(lam0) else lam0


def focal_from_vps(v1: Array, v2: Array) -> float:
    """f~ (scaled units) from two orthogonal vanishing points (homogeneous, principal point at
    the origin); NaN when not real (f~^2 <= 0) or a VP is at infinity."""
    den = v1[2] * v2[2]
    if abs(den) < 1e-12:
        return float("nan")
    f2 = -(v1[0] * v2[0] + v1[1] * v2[1]) / den
    return float(np.sqrt(f2)) if f2 > 0 else float("nan")


def focal_std_vps(a: dict, b: dict) -> float:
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
    1-sigma (from the VPs' covariances, `focal_std_vps`), principal point at the centre. Above ~3:
    the three directions are not mutually orthogonal with that principal point (a VP is wrong or
    the principal point is off). Pairs with a VP at infinity are left out; NaN when fewer than
    two pairs give a focal."""
    i, j = pair
    fs = []
    for a, b in ((i, j), (i, third), (j, third)):
        f = focal_from_vps(vps[a]["v"], vps[b]["v"])
        if np.isfinite(f):
            fs.append((f, focal_std_vps(vps[a], vps[b])))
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
    """Best orthogonal pair (and third VP when one is consistent) among detected VPs, scored by
    support, a consistent third VP and the focal's 1-sigma. Returns dict(f_scaled, f_std, pair,
    third, third_angle_deg, support, score, rival) or None; rival is the best-scoring other pair
    whose focal disagrees with the chosen one by more than conf.max_triplet_sigma and by more than
    conf.max_rel_focal_std relative (None if none)."""
    cands = [c for i in range(len(vps)) for j in range(i + 1, len(vps)) if (c := _candidate(vps, i, j, conf)) is not None]
    if not cands:
        return None
    best = max(cands, key=lambda c: c["score"])
    tol = [max(conf.max_triplet_sigma * np.hypot(c["f_std"], best["f_std"]), conf.max_rel_focal_std * best["f_scaled"]) for c in cands]
    rivals = [c for c, t in zip(cands, tol) if abs(c["f_scaled"] - best["f_scaled"]) > t]
    rival = max(rivals, key=lambda c: c["score"], default=None)
    return best | {"rival": None if rival is None else {k: rival[k] for k in ("f_scaled", "pair", "third", "score")}}


def _candidate(vps: list[dict], i: int, j: int, conf: SingleViewConf) -> dict | None:
    """The orthogonal interpretation of VPs i, j (with the best third VP within ortho_tol_deg of
    orthogonal to both), or None when their focal is not real or implausible."""
    f = focal_from_vps(vps[i]["v"], vps[j]["v"])
    if not (np.isfinite(f) and conf.f_min_scaled <= f <= conf.f_max_scaled):
        return None
    std = focal_std_vps(vps[i], vps[j])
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
    return {"f_scaled": f, "f_std": std, "pair": (i, j), "third": third, "third_angle_deg": ang3, "support": support, "score": score}
