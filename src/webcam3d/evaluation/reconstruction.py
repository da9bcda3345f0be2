"""Ground-truth errors of a reconstruction (rotation, translation direction, focal, sync, 3D
after a similarity alignment), and the ground truth they are measured against."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from webcam3d import io
from webcam3d.camera import Camera
from webcam3d.evaluation.tracking import EvalConf, reference_centres
from webcam3d.recon.options import Result
from webcam3d.recon.output import trajectories_table
from webcam3d.recon.problem import Problem, State
from webcam3d.schemas import OBJECTS

Array = np.ndarray


def read_ground_truth(gt_dir: str | Path | None) -> dict | None:
    """A dataset's ground truth (cameras.json, and objects, points3d, visibility where present)
    as {"cameras": io.read_gt_cameras, "objects", "points", "visibility"}; None without
    cameras.json."""
    if not gt_dir or not (Path(gt_dir) / "cameras.json").is_file():
        return None
    gt_dir = Path(gt_dir)
    gt = {"cameras": io.read_gt_cameras(gt_dir)}
    if (gt_dir / "objects.parquet").is_file():
        gt["objects"] = io.read_table(gt_dir / "objects.parquet", OBJECTS)
    if (gt_dir / "points3d.parquet").is_file():
        gt["points"] = pd.read_parquet(gt_dir / "points3d.parquet")
    if (gt_dir / "visibility.parquet").is_file():
        gt["visibility"] = pd.read_parquet(gt_dir / "visibility.parquet")
    return gt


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
    view of that camera and frame (visibility rows of the ground truth: camera, frame,
    object_id, box x0..y1, distorted px) within the tracking evaluation's matching radius, from its box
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



def _camera_errors(problem: Problem, state: State, gt_cams: dict, c: int) -> dict:
    """Focal, distortion and (with the reference camera in gt_cams) sync errors of camera c."""
    names = problem.names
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
    return rec


def _pair_errors(state: State, gt_cams: dict, names: list[str], i: int, j: int) -> dict:
    """Relative rotation and translation direction errors (deg) of cameras i, j."""
    gi, gj = gt_cams[names[i]][0].pose, gt_cams[names[j]][0].pose
    ei, ej = state.poses[i], state.poses[j]
    r = _angle(gj.R @ gi.R.T, ej.R @ ei.R.T)
    d = _dir_angle(gi.R @ (gj.centre - gi.centre), ei.R @ (ej.centre - ei.centre))
    return {"rotation_error_deg": r, "translation_direction_error_deg": d}


def _scene_distance(gt_objects: pd.DataFrame | None, gt_points: pd.DataFrame | None, Cg: Array) -> float | None:
    """Mean distance of the true cameras Cg [C x 3] to the true scene (objects and points,
    at most about 2000 samples); None without a scene."""
    scene = []
    if gt_objects is not None and len(gt_objects):
        scene.append(gt_objects[["x", "y", "z"]].to_numpy(float))
    if gt_points is not None and len(gt_points):
        scene.append(gt_points[["x", "y", "z"]].to_numpy(float))
    if not scene:
        return None
    S = np.concatenate(scene)
    return float(np.linalg.norm(S[None, ::max(1, len(S) // 2000)] - Cg[:, None], axis=2).mean())


def _true_paths(gt_objects: pd.DataFrame) -> tuple[list[tuple[Array, Array]], dict]:
    """Per true object: (sorted times [n], positions [n x 3]), and {object_id: index}."""
    gts = []
    gt_index = {}
    for gid, g in gt_objects.sort_values("t").groupby("object_id"):
        gt_index[gid] = len(gts)
        gts.append((g.t.to_numpy(float), g[["x", "y", "z"]].to_numpy(float)))
    return gts, gt_index


def _closest_object(Ye: Array, tw: Array, gts: list[tuple[Array, Array]], g_lo: Array, g_hi: Array):
    """Index of the true object closest (median distance) to a trajectory Ye [n x 3] at world
    times tw [n] over at least half its samples, or None."""
    best = None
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
    return best[1] if best is not None else None


def _sample_objects(problem: Problem, oid, tw: Array, best, seen: tuple | None) -> tuple[Array, int]:
    """Per sample of trajectory oid (world times tw [n]): the index of the true object its
    observations show (seen = (identities, times of the observations, {object_id: index});
    sample_identities), else the trajectory's closest one `best` (-1: none); and how many
    samples that relabels."""
    gi_s = np.full(len(tw), best if best is not None else -1)
    if seen is None:
        return gi_s, 0
    ids_obs, t_obs, gt_index = seen
    mine = problem.dynamic.object_id == oid
    ids = sample_identities(tw, t_obs[mine], ids_obs[mine])
    seen_i = np.array([gt_index.get(o, -1) for o in ids.tolist()], np.int64)
    return np.where(seen_i >= 0, seen_i, gi_s), int(((seen_i >= 0) & (seen_i != gi_s)).sum())


def _trajectory_errors(problem: Problem, state: State, gt_cams: dict, gt_objects: pd.DataFrame,
                       trajectories: pd.DataFrame, visibility: pd.DataFrame | None, align: tuple,
                       Ce: Array, Cg: Array) -> tuple[dict, tuple] | None:
    """3D error of the trajectory samples against their true objects after a similarity
    (Umeyama) on the samples and the camera centres (Ce estimated, Cg true); `align` is the
    camera-based similarity that picks each trajectory's closest object. Returns (record, the
    new similarity (s, R, t)) or None when no sample has a true object."""
    names = problem.names
    s, Ra, ta = align
    t0_ref = gt_cams[names[problem.ref]][2] if names[problem.ref] in gt_cams else 0.0
    src, dst = [], []
    gts, gt_index = _true_paths(gt_objects)
    g_lo = np.array([g[0][0] for g in gts])
    g_hi = np.array([g[0][-1] for g in gts])
    seen = None
    if visibility is not None and len(problem.dynamic) > 0:
        seen = (observation_identities(problem, visibility), state.times(problem.dynamic) + t0_ref, gt_index)
    n_relabelled = 0
    for oid, tr in trajectories.groupby("object_id"):
        Xe = tr[["x", "y", "z"]].to_numpy(float)
        tw = tr.t.to_numpy(float) + t0_ref
        best = _closest_object(s * Xe @ Ra.T + ta, tw, gts, g_lo, g_hi)
        # per sample: the object its observations show, else the trajectory's closest one
        gi_s, n = _sample_objects(problem, oid, tw, best, seen)
        n_relabelled += n
        for gi in np.unique(gi_s[gi_s >= 0]):
            gt_t, gt_X = gts[gi]
            m = (gi_s == gi) & (tw >= gt_t[0]) & (tw <= gt_t[-1])
            if m.any():
                src.append(Xe[m])
                dst.append(_position_at(tw[m], gt_t, gt_X))
    if not src:
        return None
    src, dst = np.concatenate(src), np.concatenate(dst)
    s2, R2, t2 = umeyama(np.concatenate([src, Ce]), np.concatenate([dst, Cg]))
    e3 = np.linalg.norm(s2 * src @ R2.T + t2 - dst, axis=1)
    return ({"median": float(np.median(e3)), "mean": float(e3.mean()), "n": int(len(e3)), "relabelled": n_relabelled},
            (s2, R2, t2))


def _static_errors(gt_points: pd.DataFrame, cp_points: dict, align: tuple) -> dict | None:
    """3D error of the triangulated control points cp_points against their true positions
    after the similarity `align`; None when none of them has one."""
    s, Ra, ta = align
    G = gt_points.set_index(gt_points.point_id.astype(str))  # ids compared as text: 3 == "3"
    ids = [p for p in cp_points if str(p) in G.index and np.isfinite(cp_points[p]).all()]
    if not ids:
        return None
    P = np.array([cp_points[p] for p in ids])
    d = np.linalg.norm(s * P @ Ra.T + ta - G.loc[[str(p) for p in ids], ["x", "y", "z"]].to_numpy(float), axis=1)
    return {"median": float(np.median(d)), "mean": float(d.mean()), "n": int(len(d)),
            "note": "triangulated control points vs their true 3D positions"}


def gt_errors(problem: Problem, state: State, gt_cams: dict[str, tuple[Camera, float, float]],
              gt_objects: pd.DataFrame | None = None, gt_points: pd.DataFrame | None = None,
              trajectories: pd.DataFrame | None = None, cp_points: dict | None = None,
              visibility: pd.DataFrame | None = None) -> dict:
    """Ground-truth errors. gt_cams: {name: (Camera, fps, t0)} (io.read_gt_cameras);
    gt_objects: object_id, t (world clock), x, y, z; gt_points: point_id, x, y, z (true 3D
    control points); trajectories: object_id, t (reference clock), x, y, z of this
    reconstruction; cp_points: {point_id: X} control points triangulated by it (e_cp);
    visibility: the 2D ground truth of the observations (observation_identities).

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
    out: dict = {"cameras": {names[c]: _camera_errors(problem, state, gt_cams, c) for c in reg}, "pairs": {}}
    for i in reg:
        for j in reg:
            if j > i:
                out["pairs"][f"{names[i]}__{names[j]}"] = _pair_errors(state, gt_cams, names, i, j)
    rot = [v["rotation_error_deg"] for v in out["pairs"].values()]
    tdir = [v["translation_direction_error_deg"] for v in out["pairs"].values()]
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
    align = align_by_cameras(est_p, gt_p)
    Cg = np.array([gt_p[c][1] for c in reg])
    dist = _scene_distance(gt_objects, gt_points, Cg)
    if dist is not None:
        out["mean_camera_scene_distance"] = dist
    if trajectories is not None and len(trajectories) and gt_objects is not None and len(gt_objects):
        traj = _trajectory_errors(problem, state, gt_cams, gt_objects, trajectories, visibility, align,
                                  np.array([est_p[c][1] for c in reg]), Cg)
        if traj is not None:
            out["trajectory_3d_error"], align = traj
            if dist:
                out["trajectory_3d_error_pct"] = 100 * out["trajectory_3d_error"]["median"] / dist
    if gt_points is not None and len(gt_points) and cp_points:
        static = _static_errors(gt_points, cp_points, align)
        if static is not None:
            out["static_3d_error"] = static
            if dist:
                out["static_3d_error_pct"] = 100 * static["median"] / dist
    return out


def ground_truth_errors(problem: Problem, result: Result, gt: dict) -> dict:
    """gt_errors of a reconstruction (its trajectories table and triangulated control points)
    against a read_ground_truth record."""
    traj = trajectories_table(problem, result.state)
    return gt_errors(problem, result.state, gt["cameras"], gt.get("objects"), gt.get("points"), traj,
                     result.control_points, gt.get("visibility"))


def add_ground_truth(metrics: dict, problem: Problem, result: Result | None, gt: dict | None) -> dict:
    """The metrics record of a variant (webcam3d.recon.main.run_variant) with its
    "ground_truth" errors (ground_truth_errors), placed before the timing keys ("seconds"
    onwards); the record unchanged when the variant failed or there is no ground truth."""
    if result is None or gt is None:
        return metrics
    errors = ground_truth_errors(problem, result, gt)
    keys = list(metrics)
    at = keys.index("seconds") if "seconds" in keys else len(keys)
    return {**{k: metrics[k] for k in keys[:at]}, "ground_truth": errors, **{k: metrics[k] for k in keys[at:]}}
