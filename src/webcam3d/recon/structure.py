"""Structure of a partial reconstruction: static points and trajectory samples triangulated
from the registered cameras, cubic B-splines fitted to the samples, and the scene scale."""

from __future__ import annotations

import numpy as np

from webcam3d.recon import geometry as geo
from webcam3d.recon.options import ReconOptions
from webcam3d.recon.problem import Problem, State
from webcam3d.recon.spline import fit_spline
from webcam3d.recon.tracks import Tracks2D

Array = np.ndarray


def triangulate_static(problem: Problem, state: State, thr_px: float, only_new: bool = True) -> int:
    """Triangulate static tracks seen by >= 2 registered cameras; returns how many were added."""
    st = problem.static
    if not len(st):
        return 0
    inl = state.static_inlier if state.static_inlier is not None else np.ones(len(st), bool)
    use = inl & np.isin(st.cam, list(state.poses))
    if only_new:
        use &= ~np.isin(st.point_id, list(state.points))
    rows = np.flatnonzero(use)
    if not len(rows):
        return 0
    pids, group = np.unique(st.point_id[rows], return_inverse=True)
    R = np.array([state.poses[int(c)].R for c in st.cam[rows]])
    t = np.array([state.poses[int(c)].t for c in st.cam[rows]])
    xu = np.array([geo.to_normalized(state.intr[int(c)], st.uv[r][None])[0] for c, r in zip(st.cam[rows], rows)])
    X, count = geo.triangulate(group, R, t, xu, len(pids))
    ok = count >= 2
    err = np.zeros(len(rows))
    for c in np.unique(st.cam[rows]):
        m = st.cam[rows] == c
        Xi = X[group[m]]
        e, _ = geo.reprojection_errors(state.poses[int(c)].R, state.poses[int(c)].t, state.intr[int(c)],
                                       np.nan_to_num(Xi), st.uv[rows[m]])
        err[m] = np.where(np.isfinite(Xi).all(1), e, np.inf)
    worst = np.zeros(len(pids))
    np.maximum.at(worst, group, err)
    ok &= worst < thr_px
    # triangulation angle >= 1 degree between some pair of rays (use the max over views)
    n = 0
    for i in np.flatnonzero(ok):
        cams_i = st.cam[rows[group == i]]
        C = np.array([state.poses[int(c)].centre for c in cams_i])
        d = C - X[i]
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        if np.degrees(np.arccos(np.clip((d @ d.T).min(), -1, 1))) < 1.0:
            continue
        state.points[int(pids[i])] = X[i]
        n += 1
    return n


def triangulate_trajectories(problem: Problem, state: State, tracks: Tracks2D, opts: ReconOptions,
                             thr_px: float) -> dict[int, tuple[Array, Array]]:
    """Multi-view DLT of every object at sample times where >= 2 registered cameras see it.

    Returns {object_id: (times [N], X [N x 3])}.
    """
    dyn = problem.dynamic
    out = {}
    cams = sorted(state.poses)
    t_all = state.times(dyn)
    dt = opts.knot_spacing_s / 4.0
    for obj in np.unique(dyn.object_id):
        m = (dyn.object_id == obj) & np.isin(dyn.cam, cams)
        if len(np.unique(dyn.cam[m])) < 2:
            continue
        tq = np.unique(np.round(t_all[m] / dt)) * dt
        views = []
        for c in cams:
            uv = tracks.at_times(int(obj), c, tq, state.sync[c], state.dynamic_inlier)
            ok = np.isfinite(uv).all(1)
            if ok.any():
                views.append((c, np.flatnonzero(ok), uv[ok]))
        if len(views) < 2:
            continue
        keep = np.ones(sum(len(v[1]) for v in views), bool)
        for _ in range(2):
            group = np.concatenate([v[1] for v in views])
            R = np.concatenate([np.repeat(state.poses[c].R[None], len(ix), 0) for c, ix, _ in views])
            t = np.concatenate([np.repeat(state.poses[c].t[None], len(ix), 0) for c, ix, _ in views])
            xu = np.concatenate([geo.to_normalized(state.intr[c], uv) for c, _, uv in views])
            X, count = geo.triangulate(group[keep], R[keep], t[keep], xu[keep], len(tq))
            err = np.concatenate([geo.reprojection_errors(state.poses[c].R, state.poses[c].t, state.intr[c],
                                                          np.nan_to_num(X[ix]), uv)[0] for c, ix, uv in views])
            err[~np.isfinite(X[group]).all(1)] = np.inf
            keep = err < thr_px
        cnt = np.bincount(group[keep], minlength=len(tq))
        good = (cnt >= 2) & np.isfinite(X).all(1)
        if good.sum() >= 4:
            out[int(obj)] = (tq[good], X[good])
    return out


def fit_trajectory_splines(samples: dict[int, tuple[Array, Array]], opts: ReconOptions,
                           scene_scale: float) -> tuple[dict, dict]:
    """Spline pieces per object, split where samples are more than gap_split_s apart."""
    splines, owner = {}, {}
    h = opts.knot_spacing_s
    for obj, (t, X) in sorted(samples.items()):
        order = np.argsort(t)
        t, X = t[order], X[order]
        cuts = np.flatnonzero(np.diff(t) > opts.gap_split_s) + 1
        for ts, Xs in zip(np.split(t, cuts), np.split(X, cuts)):
            if len(ts) < 6 or ts[-1] - ts[0] < h:
                continue
            smooth = (0.002 / max(opts.motion_sigma_rel, 1e-9)) ** 2
            sp = fit_spline(ts, Xs, h, smooth=smooth, t0=ts[0] - 1e-6,
                            t_end=ts[-1] + 1e-6)
            s = len(splines)
            splines[s], owner[s] = sp, obj
    return splines, owner


def scene_scale(state: State) -> float:
    """Mean distance from registered camera centres to the structure (static points + splines)."""
    pts = [np.array(list(state.points.values())).reshape(-1, 3)]
    pts += [sp.ctrl for sp in state.splines.values()]
    P = np.concatenate(pts) if pts else np.zeros((0, 3))
    if not len(P):
        C = np.array([p.centre for p in state.poses.values()])
        return float(np.linalg.norm(C - C.mean(0), axis=1).mean() + 1e-9)
    C = np.array([p.centre for p in state.poses.values()])
    return float(np.median(np.linalg.norm(P[None] - C[:, None], axis=2)))
