"""Quality of a reconstruction without ground truth: e_cp (control points) and e_traj
(trajectory observations) as in the paper, the static reprojection error, cheirality, the
scene/baseline ratio and the sanity verdict built on them."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from webcam3d.recon import geometry as geo
from webcam3d.recon.ba import residuals
from webcam3d.recon.factors import project
from webcam3d.recon.problem import Problem, State

Array = np.ndarray


def _stats(e: Array) -> dict:
    e = np.asarray(e, float)
    e = e[np.isfinite(e)]
    if not len(e):
        return {"mean": None, "median": None, "n": 0}
    return {"mean": float(e.mean()), "median": float(np.median(e)), "n": int(len(e))}


def triangulate_refined(state: State, cams: list[int], uv: Array) -> Array:
    """Point seen at distorted pixels uv [V x 2] by registered cameras `cams` [V]: DLT then
    least-squares refinement of the pixel reprojection error."""
    R = np.array([state.poses[c].R for c in cams])
    t = np.array([state.poses[c].t for c in cams])
    xu = np.array([geo.to_normalized(state.intr[c], uv[i][None])[0] for i, c in enumerate(cams)])
    X, _ = geo.triangulate(np.zeros(len(cams), np.int64), R, t, xu, 1)
    X = X[0]
    if not np.isfinite(X).all():
        return X

    def fun(x):
        return np.concatenate([project(state.poses[c].R, state.poses[c].t, state.intr[c], x[None])[0] - uv[i]
                               for i, c in enumerate(cams)])

    return least_squares(fun, X, method="lm").x


def e_cp(problem: Problem, state: State, control_points: pd.DataFrame, points_out: dict | None = None) -> dict:
    """Control-point reprojection error per camera (px): each point triangulated from all
    registered cameras that see it, reprojected into each of them. points_out, if given,
    receives {point_id: X [3]} of the triangulated control points (ids as read: int or text)."""
    idx = {n: i for i, n in enumerate(problem.names)}
    errs: dict[str, list[float]] = {n: [] for n in problem.names}
    for pid, grp in control_points.groupby("point_id"):
        cams = [idx[c] for c in grp.camera if c in idx and idx[c] in state.poses]
        if len(cams) < 2:
            continue
        uv = grp[grp.camera.isin([problem.names[c] for c in cams])][["x", "y"]].to_numpy(float)
        X = triangulate_refined(state, cams, uv)
        if points_out is not None:
            points_out[pid if isinstance(pid, str) else int(pid)] = X
        for i, c in enumerate(cams):
            e = np.linalg.norm(project(state.poses[c].R, state.poses[c].t, state.intr[c], X[None])[0] - uv[i])
            errs[problem.names[c]].append(float(e) if np.isfinite(e) else np.inf)
    out = {n: _stats(v) for n, v in errs.items()}
    allv = [x for v in errs.values() for x in v]
    out["all"] = _stats(allv)
    return out


def e_traj(problem: Problem, state: State) -> dict:
    """Reprojection error (px) of the trajectory observations per camera, against the splines.
    Observations whose time no spline covers are counted as `uncovered`."""
    _, ed = residuals(problem, state)
    out = {}
    dyn = problem.dynamic
    for i, n in enumerate(problem.names):
        m = dyn.cam == i
        rec = _stats(ed[m])
        rec["uncovered"] = int((m & np.isnan(ed)).sum())
        out[n] = rec
    out["all"] = _stats(ed)
    return out


def e_static(problem: Problem, state: State) -> dict:
    es, _ = residuals(problem, state)
    st = problem.static
    out = {n: _stats(es[(st.cam == i) & state.static_inlier]) if state.static_inlier is not None else _stats(es[st.cam == i])
           for i, n in enumerate(problem.names)}
    out["all"] = _stats(es)
    return out


def front_fraction(problem: Problem, state: State) -> dict:
    """Cheirality of the reconstruction: fraction of the (inlier) static observations whose
    point lies in front of the observing camera, and the same for trajectory observations
    (spline position at the observation's time). NaN where there are none."""
    out = {"static": float("nan"), "dynamic": float("nan")}
    st = problem.static
    if len(st) and state.points:
        inl = state.static_inlier if state.static_inlier is not None else np.ones(len(st), bool)
        rows = np.flatnonzero(inl & np.isin(st.point_id, list(state.points)) & np.isin(st.cam, list(state.poses)))
        if len(rows):
            X = np.array([state.points[int(p)] for p in st.point_id[rows]])
            z = np.array([state.poses[int(c)].R[2] @ x + state.poses[int(c)].t[2] for c, x in zip(st.cam[rows], X)])
            out["static"] = float(np.mean(z > 0))
    dyn = problem.dynamic
    if len(dyn) and state.splines:
        t = state.times(dyn)
        inl = state.dynamic_inlier if state.dynamic_inlier is not None else np.ones(len(dyn), bool)
        front, n = 0, 0
        for s, sp in state.splines.items():
            m = inl & (dyn.object_id == state.spline_object[s]) & sp.contains(t) & np.isin(dyn.cam, list(state.poses))
            for c in np.unique(dyn.cam[m]):
                mc = m & (dyn.cam == c)
                z = sp.evaluate(t[mc]) @ state.poses[int(c)].R[2] + state.poses[int(c)].t[2]
                front += int(np.sum(z > 0))
                n += len(z)
        if n:
            out["dynamic"] = front / n
    return out


def scene_baseline_ratio(state: State) -> float:
    """Median distance of the structure (static points, spline control points) to the nearest
    registered camera centre, over the largest baseline: very large means a degenerate
    (exploded) scale. NaN with fewer than two cameras or no structure."""
    C = np.array([p.centre for p in state.poses.values()])
    P = [np.array(list(state.points.values())).reshape(-1, 3)] + [sp.ctrl for sp in state.splines.values()]
    P = np.concatenate(P)
    if len(C) < 2 or not len(P):
        return float("nan")
    base = float(np.linalg.norm(C[:, None] - C[None], axis=2).max())
    d = np.linalg.norm(P[:, None] - C[None], axis=2).min(1)
    return float(np.median(d) / max(base, 1e-12))


def sanity(metrics: dict, front: dict, ratio: float, max_e_cp: float, max_e_traj: float, min_front: float,
           max_ratio: float) -> list[str]:
    """Reasons why a reconstruction is broken (empty if none): e_cp mean or e_traj median
    beyond the thresholds (px), too little structure in front of the cameras, exploded scale."""
    why = []
    ecp = ((metrics.get("e_cp") or {}).get("all") or {}).get("mean")
    if ecp is not None and not ecp <= max_e_cp:
        why.append(f"control-point error {ecp:.3g} px > {max_e_cp:g} px")
    etr = ((metrics.get("e_traj") or {}).get("all") or {}).get("median")
    if etr is not None and not etr <= max_e_traj:
        why.append(f"trajectory reprojection error (median) {etr:.3g} px > {max_e_traj:g} px")
    for k in ("static", "dynamic"):
        v = front.get(k)
        if v is not None and np.isfinite(v) and v < min_front:
            why.append(f"only {v:.0%} of the {k} observations are in front of their camera (< {min_front:.0%})")
    if np.isfinite(ratio) and ratio > max_ratio:
        why.append(f"scene distance is {ratio:.3g} x the baseline (> {max_ratio:g}): degenerate scale")
    return why
