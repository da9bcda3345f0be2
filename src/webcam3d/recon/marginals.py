"""Marginal covariances of the last optimisation of a `State` (GTSAM Marginals, with a dense
SVD fallback for small, poorly conditioned systems) and the 1-sigmas of the relative poses."""

from __future__ import annotations

import logging

import gtsam
import numpy as np

from webcam3d.recon import factors as F
from webcam3d.recon.graph import Graph
from webcam3d.recon.lm import evaluate_at
from webcam3d.recon.problem import State

log = logging.getLogger(__name__)
Array = np.ndarray


def _marginals(state: State) -> gtsam.Marginals:
    """GTSAM Marginals of the last optimisation of `state` (raises RuntimeError where the
    system is indeterminant), computed once per optimisation: marginal_covariances and
    relative_pose_sigmas share them (each costs a full linearisation and a factorisation)."""
    G, res = state._graph, state._result
    cached = getattr(state, "_marginals_of", None)
    if cached is None or cached[0] is not G or cached[1] is not res:
        evaluate_at(G, res, True)
        try:
            m = gtsam.Marginals(G.graph, res)
        except RuntimeError as exc:
            m = exc
        cached = state._marginals_of = (G, res, m)
    if isinstance(cached[2], RuntimeError):
        raise cached[2]
    return cached[2]


def marginal_covariances(state: State) -> dict[str, Array]:
    """Marginal covariances of poses (6x6, tangent [omega, v]), intrinsics and sync from the
    last optimisation of `state` (empty if unavailable)."""
    G, res = getattr(state, "_graph", None), getattr(state, "_result", None)
    if G is None:
        return {}
    out = {}
    try:
        M = _marginals(state)
        for c in state.poses if not G.fixed_cameras else []:
            out[f"pose_{c}"] = M.marginalCovariance(F.pose_key(c))
            out[f"intr_{c}"] = M.marginalCovariance(F.intr_key(c))
        for c in G.sync_cams:
            out[f"sync_{c}"] = M.marginalCovariance(F.sync_key(c))
    except RuntimeError as exc:  # indeterminant system
        log.warning("marginals unavailable: %s", exc)
    return out


def _dense_camera_covariance(G: "Graph", values: gtsam.Values, cams: list[int],
                             max_columns: int = 3000) -> tuple[Array, dict[int, float]] | None:
    """Fallback of the GTSAM marginals for a poorly conditioned system (Cholesky fails, e.g.
    points on the baseline next to the stiff gauge and principal-point priors): the joint
    covariance of the poses of `cams` [6C x 6C] and their focal variances from the SVD
    pseudo-inverse of the whitened dense Jacobian. None when the system has more than
    max_columns unknowns."""
    keys = [F.pose_key(c) for c in cams] + [F.intr_key(c) for c in cams]
    kset = set(keys)
    rest = [k for k in values.keys() if k not in kset]
    if values.dim() > max_columns:
        return None
    lin = G.graph.linearize(values)
    order = gtsam.Ordering()
    for k in keys + rest:
        order.push_back(k)
    A = lin.jacobian(order)[0]
    _, S, Vt = np.linalg.svd(A, full_matrices=False)
    keep = S > S[0] * 1e-12
    m = 6 * len(cams) + 4 * len(cams)
    V = Vt[keep, :m].T / S[keep]
    cov = V @ V.T
    f_var = {c: float(cov[6 * len(cams) + 4 * i, 6 * len(cams) + 4 * i]) for i, c in enumerate(cams)}
    return cov[: 6 * len(cams), : 6 * len(cams)], f_var


def relative_pose_sigmas(state: State, anchor: int) -> dict[int, dict[str, float]]:
    """1-sigma of each registered camera's pose relative to camera `anchor`, from the joint
    marginal covariance of the last optimisation of `state` (GTSAM Marginals; the gauge
    priors cancel in relative quantities). Per camera c != anchor: `rotation_deg` (the
    relative rotation R_c R_a^T, root of the trace of its 3x3 covariance) and
    `translation_direction_deg` (the unit baseline direction R_a (C_c - C_a) / |.| in the
    anchor's frame, root of the trace of its covariance), both by first-order propagation
    (numerical Jacobian), and `focal_rel` (the focal's marginal 1-sigma over the focal).
    Observation noise is the BA's sigma_px. Where GTSAM's Cholesky fails (a poorly
    conditioned system), a dense SVD pseudo-inverse is used for small problems
    (_dense_camera_covariance). Empty if unavailable (no graph, fixed cameras);
    {"indeterminant": message} when neither works."""
    G, res = getattr(state, "_graph", None), getattr(state, "_result", None)
    if G is None or G.fixed_cameras or anchor not in state.poses or len(state.poses) < 2:
        return {}
    cams = [anchor] + [c for c in sorted(state.poses) if c != anchor]
    try:
        M = _marginals(state)
        C = M.jointMarginalCovariance(gtsam.KeyVector([F.pose_key(c) for c in cams])).fullMatrix()
        f_var = {c: float(M.marginalCovariance(F.intr_key(c))[0, 0]) for c in cams}
    except RuntimeError as exc:  # indeterminant, or too poorly conditioned for Cholesky
        evaluate_at(G, res, True)  # the graph's callbacks read the batch armed at res
        dense = _dense_camera_covariance(G, res, cams)
        if dense is None:
            log.warning("relative pose sigmas unavailable: %s", str(exc)[:200])
            return {"indeterminant": str(exc).strip().splitlines()[0][:200] if str(exc).strip() else type(exc).__name__}
        C, f_var = dense
    f_sig = {c: float(np.sqrt(max(f_var[c], 0.0)) / res.atVector(F.intr_key(c))[0]) for c in cams}
    T = [res.atPose3(F.pose_key(c)) for c in cams]

    def feature(xa: Array, xc: Array, Tc: gtsam.Pose3, R0: Array) -> Array:
        # (rotation vector of the change of R_c R_a^T from R0, unit baseline direction in a's frame)
        a, c = T[0].retract(xa), Tc.retract(xc)
        Ra, Rc = a.rotation().matrix(), c.rotation().matrix()
        Ca, Cc = -Ra.T @ np.asarray(a.translation()), -Rc.T @ np.asarray(c.translation())
        d = Ra @ (Cc - Ca)
        return np.r_[gtsam.Rot3.Logmap(gtsam.Rot3(Rc @ Ra.T @ R0.T)), d / np.linalg.norm(d)]

    out = {}
    h = 1e-7
    for i, c in enumerate(cams[1:], start=1):
        R0 = T[i].rotation().matrix() @ T[0].rotation().matrix().T
        f0 = feature(np.zeros(6), np.zeros(6), T[i], R0)
        J = np.zeros((6, 12))
        for j in range(12):
            e = np.zeros(12)
            e[j] = h
            J[:, j] = (feature(e[:6], e[6:], T[i], R0) - f0) / h
        idx = np.r_[0:6, 6 * i: 6 * i + 6]
        S = J @ C[np.ix_(idx, idx)] @ J.T
        out[c] = {"rotation_deg": float(np.degrees(np.sqrt(max(np.trace(S[:3, :3]), 0.0)))),
                  "translation_direction_deg": float(np.degrees(np.sqrt(max(np.trace(S[3:, 3:]), 0.0)))),
                  "focal_rel": f_sig[c]}
    if out:
        out[anchor] = {"focal_rel": f_sig[anchor]}
    return out
