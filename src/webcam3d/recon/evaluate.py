"""Evaluation of a reconstruction: e_cp (control points) and e_traj (trajectory observations)
as in the paper, plus ground-truth errors (rotation, translation direction, focal, sync, 3D
after a similarity alignment)."""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.optimize import least_squares

from webcam3d.camera import Camera
from webcam3d.evaluation.tracking import EvalConf, reference_centres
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
    receives {point_id: X [3]} of the triangulated control points."""
    idx = {n: i for i, n in enumerate(problem.names)}
    errs: dict[str, list[float]] = {n: [] for n in problem.names}
    for pid, grp in control_points.groupby("point_id"):
        cams = [idx[c] for c in grp.camera if c in idx and idx[c] in state.poses]
        if len(cams) < 2:
            continue
        uv = grp[grp.camera.isin([problem.names[c] for c in cams])][["x", "y"]].to_numpy(float)
        X = triangulate_refined(state, cams, uv)
        if points_out is not None:
            points_out[int(pid)] = X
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


# ---------------------------------------------------------------- ground truth
def umeyama(src: Array, dst: Array, with_scale: bool = True) -> tuple[float, Array, Array]:
    """Similarity (s, R, t) minimising || dst - (s R src + t) ||^2; src, dst [N x 3]."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    S = xd.T @ xs / len(src)
    U, D, Vt = np.linalg.svd(S)
    E = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        E[2, 2] = -1
    R = U @ E @ Vt
    var = (xs**2).sum() / len(src)
    s = float(np.trace(np.diag(D) @ E) / var) if with_scale else 1.0
    return s, R, mu_d - s * R @ mu_s


def align_by_cameras(est: dict[int, tuple[Array, Array]], gt: dict[int, tuple[Array, Array]]) -> tuple[float, Array, Array]:
    """Similarity gt_from_est from camera poses {cam: (R cam_from_world, centre)} of both."""
    cams = sorted(set(est) & set(gt))
    M = sum(gt[c][0].T @ est[c][0] for c in cams)
    U, _, Vt = np.linalg.svd(M)
    Ra = U @ np.diag([1, 1, np.linalg.det(U @ Vt)]) @ Vt
    Ce = np.array([est[c][1] for c in cams])
    Cg = np.array([gt[c][1] for c in cams])
    if len(cams) >= 2:
        de = np.linalg.norm(Ce[:, None] - Ce[None], axis=2).sum()
        dg = np.linalg.norm(Cg[:, None] - Cg[None], axis=2).sum()
        s = dg / max(de, 1e-12)
    else:
        s = 1.0
    t = (Cg - s * Ce @ Ra.T).mean(0)
    return s, Ra, t


def _angle(Ra: Array, Rb: Array) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra.T @ Rb) - 1) / 2, -1, 1))))


def _dir_angle(a: Array, b: Array) -> float:
    a, b = a / np.linalg.norm(a), b / np.linalg.norm(b)
    return float(np.degrees(np.arccos(np.clip(a @ b, -1, 1))))


def _position_at(t: Array, gt_t: Array, gt_X: Array) -> Array:
    """[n x 3] a true object's position at times t, linearly interpolated (times gt_t sorted)."""
    return np.column_stack([np.interp(t, gt_t, gt_X[:, k]) for k in range(3)])


def observation_identities(problem: Problem, visibility: pd.DataFrame) -> Array:
    """The true object each dynamic observation shows, [M] (-1: none): the nearest object in
    view of that camera and frame (visibility rows of a twin: camera, frame, object_id, box
    x0..y1, distorted px) within the tracking evaluation's matching radius, from its box
    centre (webcam3d.evaluation.tracking: reference_centres, EvalConf)."""
    dyn = problem.dynamic
    out = np.full(len(dyn), -1, np.int64)
    ec = EvalConf()
    vis = visibility[visibility.visible_fraction > 0]
    for c in np.unique(dyn.cam):
        g = vis[vis.camera == problem.names[c]].sort_values("frame", kind="stable")
        if g.empty:
            continue
        idx = np.flatnonzero(dyn.cam == c)
        fv = g.frame.to_numpy(np.int64)
        centre = reference_centres(g, ec.reference)
        radius = np.maximum(ec.min_radius_px, ec.radius_fraction * np.hypot(g.x1 - g.x0, g.y1 - g.y0).to_numpy(float))
        # every (observation, object in view in its frame) pair
        fo = np.rint(dyn.frame[idx]).astype(np.int64)
        lo = np.searchsorted(fv, fo, "left")
        n = np.searchsorted(fv, fo, "right") - lo
        obs = np.repeat(np.arange(len(idx)), n)
        row = np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + np.repeat(lo, n)
        d = np.linalg.norm(dyn.uv[idx][obs] - centre[row], axis=1)
        ok = d <= radius[row]
        if not ok.any():
            continue
        obs, row, d = obs[ok], row[ok], d[ok]
        first = np.lexsort((row, d, obs))  # per observation the nearest (the first row on ties)
        obs, row = obs[first], row[first]
        keep = np.r_[True, obs[1:] != obs[:-1]]
        out[idx[obs[keep]]] = g.object_id.to_numpy()[row[keep]]
    return out


def sample_identities(t: Array, t_obs: Array, ids_obs: Array, window_s: float = 0.5) -> Array:
    """For samples at times t [n] of one trajectory: the true object its observation nearest in
    time shows (observations at times t_obs with identities ids_obs, -1 = none; only those
    within window_s count), [n] (-1: none). The samples of trajectories_table are at the
    observations' own times, so each gets the identity of the observation it comes from."""
    out = np.full(len(t), -1, np.int64)
    ok = ids_obs >= 0
    if not ok.any():
        return out
    order = np.argsort(t_obs[ok], kind="stable")
    to, io_ = t_obs[ok][order], ids_obs[ok][order]
    hi = np.searchsorted(to, t).clip(0, len(to) - 1)
    lo = (hi - 1).clip(0)
    j = np.where(np.abs(to[lo] - t) <= np.abs(to[hi] - t), lo, hi)
    near = np.abs(to[j] - t) <= window_s
    out[near] = io_[j[near]]
    return out


def gt_errors(problem: Problem, state: State, gt_cams: dict[str, tuple[Camera, float, float]],
              gt_objects: pd.DataFrame | None = None, gt_points: pd.DataFrame | None = None,
              trajectories: pd.DataFrame | None = None, cp_points: dict | None = None,
              visibility: pd.DataFrame | None = None) -> dict:
    """Ground-truth errors. gt_cams: {name: (Camera, fps, t0)} (io.read_gt_cameras);
    gt_objects: object_id, t (world clock), x, y, z; gt_points: point_id, x, y, z (true 3D
    control points); trajectories: object_id, t (reference clock), x, y, z of this
    reconstruction; cp_points: {point_id: X} control points triangulated by it (e_cp);
    visibility: the twin's 2D ground truth (observation_identities).

    Each trajectory sample is compared with the true object its observation shows
    (sample_identities; needs visibility): a trajectory whose tracks follow one
    person and then, in both cameras, another who met them is right in 3D, and its identity
    change is a tracking error (counted by the tracking evaluation), not a 3D one. Samples
    without such an identity, and every sample without visibility, are compared with the one
    true object the whole trajectory is closest to by time and position (after a camera-based
    similarity). The 3D errors are after a similarity (Umeyama) on trajectory samples and
    camera centres; static 3D error = triangulated control points against the true ones."""
    names = problem.names
    reg = [c for c in sorted(state.poses) if names[c] in gt_cams]
    out: dict = {"cameras": {}, "pairs": {}}
    for c in reg:
        cam_gt, fps, t0 = gt_cams[names[c]]
        rec = {"focal_error_pct": 100 * abs(state.intr[c][0] - cam_gt.intrinsics.f) / cam_gt.intrinsics.f,
               "k_error": float(state.intr[c][3] - cam_gt.intrinsics.k)}
        ref_name = names[problem.ref]
        if ref_name in gt_cams:
            t0_ref = gt_cams[ref_name][2]
            a, b = state.sync[c]
            # frame j of camera c: true ref-clock time t0_c - t0_ref + j / fps
            dyn = problem.dynamic
            frames = dyn.frame[dyn.cam == c]
            j = np.array([frames.min(), frames.max()]) if len(frames) else np.array([0.0, 100.0])
            err = (a * j + b) - (t0 - t0_ref + j / fps)
            rec["sync_error_s"] = float(np.abs(err).max())
            rec["sync_error_frames"] = float(np.abs(err).max() * fps)
            rec["alpha_error_rel"] = float(abs(a * fps - 1.0))
        out["cameras"][names[c]] = rec
    rot, tdir = [], []
    for i in reg:
        for j in reg:
            if j <= i:
                continue
            gi, gj = gt_cams[names[i]][0].pose, gt_cams[names[j]][0].pose
            ei, ej = state.poses[i], state.poses[j]
            r = _angle(gj.R @ gi.R.T, ej.R @ ei.R.T)
            d = _dir_angle(gi.R @ (gj.centre - gi.centre), ei.R @ (ej.centre - ei.centre))
            out["pairs"][f"{names[i]}__{names[j]}"] = {"rotation_error_deg": r, "translation_direction_error_deg": d}
            rot.append(r)
            tdir.append(d)
    out["rotation_error_deg"] = max(rot) if rot else None
    out["translation_direction_error_deg"] = max(tdir) if tdir else None
    foc = [v["focal_error_pct"] for v in out["cameras"].values()]
    out["focal_error_pct"] = max(foc) if foc else None
    se = [v["sync_error_s"] for v in out["cameras"].values() if "sync_error_s" in v]
    out["sync_error_s"] = max(se) if se else None
    if len(reg) < 2:
        return out
    est_p = {c: (state.poses[c].R, state.poses[c].centre) for c in reg}
    gt_p = {c: (gt_cams[names[c]][0].pose.R, gt_cams[names[c]][0].pose.centre) for c in reg}
    s, Ra, ta = align_by_cameras(est_p, gt_p)
    Cg = np.array([gt_p[c][1] for c in reg])
    scene = []
    if gt_objects is not None and len(gt_objects):
        scene.append(gt_objects[["x", "y", "z"]].to_numpy(float))
    if gt_points is not None and len(gt_points):
        scene.append(gt_points[["x", "y", "z"]].to_numpy(float))
    if scene:
        S = np.concatenate(scene)
        dist = float(np.linalg.norm(S[None, ::max(1, len(S) // 2000)] - Cg[:, None], axis=2).mean())
        out["mean_camera_scene_distance"] = dist
    else:
        dist = None
    if trajectories is not None and len(trajectories) and gt_objects is not None and len(gt_objects):
        t0_ref = gt_cams[names[problem.ref]][2] if names[problem.ref] in gt_cams else 0.0
        src, dst = [], []
        gts = []  # per true object: sorted times [n], positions [n x 3]
        gt_index = {}
        for gid, g in gt_objects.sort_values("t").groupby("object_id"):
            gt_index[gid] = len(gts)
            gts.append((g.t.to_numpy(float), g[["x", "y", "z"]].to_numpy(float)))
        g_lo = np.array([g[0][0] for g in gts])
        g_hi = np.array([g[0][-1] for g in gts])
        seen_obs = visibility is not None and len(problem.dynamic) > 0
        if seen_obs:
            ids_obs = observation_identities(problem, visibility)
            t_obs = state.times(problem.dynamic) + t0_ref
        n_relabelled = 0
        for oid, tr in trajectories.groupby("object_id"):
            Xe = tr[["x", "y", "z"]].to_numpy(float)
            tw = tr.t.to_numpy(float) + t0_ref
            best = None
            Ye = s * Xe @ Ra.T + ta
            probe = np.unique(np.linspace(0, len(tw) - 1, min(len(tw), 15)).astype(int))
            cands = []
            for gi in np.flatnonzero((g_hi >= tw.min()) & (g_lo <= tw.max())):
                gt_t, gt_X = gts[gi]
                inside = (tw >= gt_t[0]) & (tw <= gt_t[-1])
                if inside.sum() < max(3, 0.5 * len(tw)):
                    continue
                # a quick look at a few samples first, the full comparison for the closest ones
                pi = probe[inside[probe]]
                if len(pi):
                    Xp = _position_at(tw[pi], gt_t, gt_X)
                    cands.append((float(np.median(np.linalg.norm(Ye[pi] - Xp, axis=1))), gi, inside))
            for _, gi, inside in sorted(cands, key=lambda c: c[0])[:3]:
                gt_t, gt_X = gts[gi]
                Xg = _position_at(tw[inside], gt_t, gt_X)
                d = np.median(np.linalg.norm(Ye[inside] - Xg, axis=1))
                if best is None or d < best[0]:
                    best = (d, gi)
            # per sample: the object its observations show, else the trajectory's closest one
            gi_s = np.full(len(tw), best[1] if best is not None else -1)
            if seen_obs:
                mine = problem.dynamic.object_id == oid
                seen = sample_identities(tw, t_obs[mine], ids_obs[mine])
                seen_i = np.array([gt_index.get(o, -1) for o in seen.tolist()], np.int64)
                n_relabelled += int(((seen_i >= 0) & (seen_i != gi_s)).sum())
                gi_s = np.where(seen_i >= 0, seen_i, gi_s)
            for gi in np.unique(gi_s[gi_s >= 0]):
                gt_t, gt_X = gts[gi]
                m = (gi_s == gi) & (tw >= gt_t[0]) & (tw <= gt_t[-1])
                if m.any():
                    src.append(Xe[m])
                    dst.append(_position_at(tw[m], gt_t, gt_X))
        if src:
            src, dst = np.concatenate(src), np.concatenate(dst)
            Ce = np.array([est_p[c][1] for c in reg])
            s2, R2, t2 = umeyama(np.concatenate([src, Ce]), np.concatenate([dst, Cg]))
            e3 = np.linalg.norm(s2 * src @ R2.T + t2 - dst, axis=1)
            out["trajectory_3d_error"] = {"median": float(np.median(e3)), "mean": float(e3.mean()), "n": int(len(e3)),
                                          "relabelled": n_relabelled}
            if dist:
                out["trajectory_3d_error_pct"] = 100 * float(np.median(e3)) / dist
            s, Ra, ta = s2, R2, t2
    if gt_points is not None and len(gt_points) and cp_points:
        G = gt_points.set_index("point_id")
        ids = [p for p in cp_points if p in G.index and np.isfinite(cp_points[p]).all()]
        if ids:
            P = np.array([cp_points[p] for p in ids])
            d = np.linalg.norm(s * P @ Ra.T + ta - G.loc[ids, ["x", "y", "z"]].to_numpy(float), axis=1)
            out["static_3d_error"] = {"median": float(np.median(d)), "mean": float(d.mean()), "n": int(len(d)),
                                      "note": "triangulated control points vs their true 3D positions"}
            if dist:
                out["static_3d_error_pct"] = 100 * float(np.median(d)) / dist
    return out
