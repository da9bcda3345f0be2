"""Tables of a reconstruction (cameras, trajectories) and the COLMAP model description."""

from __future__ import annotations

import numpy as np
import pandas as pd

from webcam3d.camera import Pose
from webcam3d.recon.problem import Problem, State

Array = np.ndarray


def cameras_table(problem: Problem, state: State) -> pd.DataFrame:
    """schemas.CAMERAS rows for the registered cameras, with params (list), registered flag and
    marginal covariances: pose_cov (6x6 row-major, tangent [omega, v] of cam_from_world),
    intr_cov (4x4, f cx cy k) and sync_cov (2x2, alpha beta; zeros where sync was held fixed)."""
    rows = []
    for c, cam in enumerate(problem.cams):
        if c not in state.poses:
            continue
        P: Pose = state.poses[c]
        q = P.quat_wxyz
        a, b = state.sync[c]
        cov = state.covariances
        rows.append({
            "camera": cam.name, "width": cam.intrinsics.width, "height": cam.intrinsics.height,
            "model": "SIMPLE_DIVISION", "params": [float(x) for x in state.intr[c]],
            "qw": q[0], "qx": q[1], "qy": q[2], "qz": q[3], "tx": P.t[0], "ty": P.t[1], "tz": P.t[2],
            "alpha": float(a), "beta": float(b), "fps": float(cam.fps),
            "pose_cov": np.asarray(cov.get(f"pose_{c}", np.full((6, 6), np.nan))).ravel().tolist(),
            "intr_cov": np.asarray(cov.get(f"intr_{c}", np.full((4, 4), np.nan))).ravel().tolist(),
            "sync_cov": np.asarray(cov.get(f"sync_{c}", np.zeros((2, 2)))).ravel().tolist(),
        })
    return pd.DataFrame(rows)


def trajectories_table(problem: Problem, state: State, step_s: float | None = None) -> pd.DataFrame:
    """Samples of every spline at the reference-clock times of its observations (or every
    step_s seconds): object_id, t, x, y, z, segment (spline piece)."""
    from webcam3d.recon.graph import spline_assignment

    parts = []
    sid, t = spline_assignment(problem, state)
    for s, sp in state.splines.items():
        if step_s:
            ts = np.arange(sp.t0, sp.t_end, step_s)
        else:
            ts = np.unique(t[(sid == s) & np.isin(problem.dynamic.cam, list(state.poses))])
        if not len(ts):
            continue
        X = sp.evaluate(ts)
        parts.append(pd.DataFrame({"object_id": state.spline_object[s], "t": ts, "x": X[:, 0], "y": X[:, 1],
                                   "z": X[:, 2], "segment": s}))
    if not parts:
        return pd.DataFrame({"object_id": pd.Series(dtype="int64"), "t": pd.Series(dtype=float),
                             "x": pd.Series(dtype=float), "y": pd.Series(dtype=float), "z": pd.Series(dtype=float),
                             "segment": pd.Series(dtype="int64")})
    return pd.concat(parts, ignore_index=True).sort_values(["object_id", "t"]).reset_index(drop=True)


def colmap_description(problem: Problem, state: State) -> tuple[list[dict], Array, list]:
    """Arguments for io.write_colmap_text: cameras, static points and their inlier observations."""
    order = sorted(state.poses)
    cams = [{"name": problem.cams[c].name, "model": "SIMPLE_DIVISION", "width": problem.cams[c].intrinsics.width,
             "height": problem.cams[c].intrinsics.height, "params": list(state.intr[c]), "R": state.poses[c].R,
             "t": state.poses[c].t} for c in order]
    pos = {c: i for i, c in enumerate(order)}
    st = problem.static
    inl = state.static_inlier if state.static_inlier is not None else np.ones(len(st), bool)
    pts, obs = [], []
    for p, X in sorted(state.points.items()):
        m = np.flatnonzero((st.point_id == p) & inl & np.isin(st.cam, order))
        if len(m) >= 2:
            pts.append(X)
            obs.append([(pos[int(st.cam[r])], st.uv[r]) for r in m])
    return cams, np.array(pts).reshape(-1, 3), obs
