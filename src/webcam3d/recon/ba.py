"""Bundle adjustment of a `State` as one GTSAM factor graph (static points + spline
trajectories + cameras + intrinsics + sync): one optimisation (`optimise`), its residuals and
the outlier flags. The graph is built in webcam3d.recon.graph, solved in webcam3d.recon.lm;
marginal covariances are in webcam3d.recon.marginals."""

from __future__ import annotations

import logging
import time
from dataclasses import replace

import gtsam
import numpy as np

from webcam3d.camera import Pose
from webcam3d.recon import factors as F
from webcam3d.recon.graph import BAOptions, Graph, build_graph, spline_assignment
from webcam3d.recon.lm import evaluate_at, levenberg_marquardt
from webcam3d.recon.problem import Problem, State
from webcam3d.recon.spline import Spline

log = logging.getLogger(__name__)
Array = np.ndarray


def optimise(problem: Problem, state: State, opts: BAOptions, gauge: tuple[int, int, float]) -> tuple[State, dict]:
    """One optimisation of the whole graph; returns the new state and a summary."""
    t_start, c_start = time.perf_counter(), time.process_time()
    G = build_graph(problem, state, opts, gauge)
    t_build = time.perf_counter() - t_start
    err0 = evaluate_at(G, G.values, False)
    res, iters, ok = levenberg_marquardt(G, G.values, opts.max_iterations, opts.rel_tol, max_work=opts.max_work)
    info = {"error_before": err0, "error_after": evaluate_at(G, res, False), "iterations": iters,
            "method": "levenberg-marquardt", "converged": ok,
            "factors": G.lazy.size(), "seconds": time.perf_counter() - t_start, "cpu_seconds": time.process_time() - c_start,
            "build_seconds": t_build,
            "static_factors": len(G.static_factors), "spline_factors": len(G.dynamic_factors),
            "spline_observations": int(sum(len(r) for r in G.dynamic_rows)), "rows": G.rows}
    log.info("BA: %d factors (%d static, %d spline, %d residual rows), error %.4g -> %.4g in %d LM iterations, "
             "%.2f s (%.2f s CPU)", info["factors"], info["static_factors"], info["spline_factors"], G.rows, err0,
             info["error_after"], iters, info["seconds"], info["cpu_seconds"])
    new = _read_back(problem, state, G, res)
    new._graph = G  # kept for marginals
    new._result = res
    return new, info


def reject_outliers(problem: Problem, state: State, thr_px: float, opts: BAOptions) -> tuple[State, int]:
    """Flag observations with reprojection error above thr_px; drop points left with < 2 views."""
    es, ed = residuals(problem, state)
    n = 0
    if opts.use_static and len(es):
        inl = state.static_inlier if state.static_inlier is not None else np.ones(len(es), bool)
        bad = np.isfinite(es) & (es > thr_px) | np.isinf(es)
        n += int((inl & bad).sum())
        state.static_inlier = inl & ~bad
        st = problem.static
        ok = state.static_inlier & np.isin(st.cam, list(state.poses))
        cnt = np.bincount(st.point_id[ok], minlength=int(st.point_id.max()) + 1) if len(st) else []
        for p in list(state.points):
            if cnt[p] < 2:
                del state.points[p]
    if opts.use_dynamic and len(ed):
        inl = state.dynamic_inlier if state.dynamic_inlier is not None else np.ones(len(ed), bool)
        bad = np.isfinite(ed) & (ed > thr_px) | np.isinf(ed)
        n += int((inl & bad).sum())
        state.dynamic_inlier = inl & ~bad
    return state, n


def _read_back(problem: Problem, state: State, G: Graph, res: gtsam.Values) -> State:
    new = replace(state, poses=dict(state.poses), intr=dict(state.intr), sync=dict(state.sync),
                  points=dict(state.points), splines=dict(state.splines))
    for c in state.poses if res.exists(F.pose_key(next(iter(state.poses)))) else []:
        T = res.atPose3(F.pose_key(c))
        new.poses[c] = Pose(T.rotation().matrix(), np.asarray(T.translation()))
        new.intr[c] = np.asarray(res.atVector(F.intr_key(c)))
    for c in G.sync_cams:
        a, b = res.atVector(F.sync_key(c))
        new.sync[c] = (float(a), float(b))
    for p in state.points:
        if res.exists(F.point_key(p)):
            new.points[p] = np.asarray(res.atPoint3(F.point_key(p)))
    for s, sp in state.splines.items():
        if res.exists(F.ctrl_key(s, 0)):
            ctrl = np.array([res.atPoint3(F.ctrl_key(s, j)) for j in range(sp.n)])
            new.splines[s] = Spline(sp.t0, sp.h, ctrl)
    return new


def residuals(problem: Problem, state: State) -> tuple[Array, Array]:
    """Pixel reprojection errors of every static and dynamic observation (NaN where the
    camera is unregistered or the structure is missing)."""
    st, dyn = problem.static, problem.dynamic
    es = np.full(len(st), np.nan)
    for c in state.poses:
        P, K = state.poses[c], state.intr[c]
        m = np.flatnonzero((st.cam == c) & np.isin(st.point_id, list(state.points)))
        if len(m):
            X = np.array([state.points[int(p)] for p in st.point_id[m]])
            es[m] = np.linalg.norm(F.project(P.R, P.t, K, X) - st.uv[m], axis=1)
            behind = X @ P.R[2] + P.t[2] <= 0
            es[m[behind]] = np.inf
    ed = np.full(len(dyn), np.nan)
    if len(dyn) and state.splines:
        sid, t = spline_assignment(problem, state)
        for c in state.poses:
            P, K = state.poses[c], state.intr[c]
            for s, sp in state.splines.items():
                m = np.flatnonzero((dyn.cam == c) & (sid == s))
                if len(m):
                    X = sp.evaluate(t[m])
                    ed[m] = np.linalg.norm(F.project(P.R, P.t, K, X) - dyn.uv[m], axis=1)
                    ed[m[X @ P.R[2] + P.t[2] <= 0]] = np.inf
    return es, ed
