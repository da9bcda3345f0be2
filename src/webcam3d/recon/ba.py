"""Bundle adjustment of a `State` as one GTSAM factor graph (static points + spline
trajectories + cameras + intrinsics + sync), with outlier flags and marginal covariances."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace

import gtsam
import numpy as np

from webcam3d.camera import Pose
from webcam3d.recon import factors as F
from webcam3d.recon.problem import Problem, State
from webcam3d.recon.spline import Spline, basis

log = logging.getLogger(__name__)
Array = np.ndarray


@dataclass(frozen=True)
class BAOptions:
    use_static: bool = True
    use_dynamic: bool = True
    optimise_sync: bool = True
    robust: F.Robust = F.Robust(1.0, "huber", 2.0)
    f_prior_rel: float = 0.2  # sigma of the focal prior, fraction of the initial focal
    k_prior: float = 0.2  # sigma of the distortion prior (normalised division k)
    pp_prior_px: float = 0.0  # sigma of the principal point prior; 0 = held fixed
    alpha_prior_rel: float = 0.01  # sigma of the alpha prior, fraction of alpha
    beta_prior_s: float = 2.0  # sigma of the beta prior (s)
    motion_sigma: float = 0.0  # sigma of control-point second differences (scene units); 0 = tiny default
    static_chunk: int = 48
    ctrl_per_factor: int = 24
    max_iterations: int = 60
    rel_tol: float = 1e-5  # stop when the error falls by less than this fraction
    fix_cameras: bool = False  # hold poses, intrinsics and sync (structure-only refinement)


GAUGE_SIGMA = 1e-2  # gauge priors (anchor pose, scale): any value fixes the gauge; moderate keeps GN well conditioned
PP_FIXED_PX = 1e-2  # principal point "held fixed"
FIXED_F_REL, FIXED_K = 1e-5, 1e-4  # intrinsics "held fixed"


@dataclass
class Graph:
    graph: gtsam.NonlinearFactorGraph
    values: gtsam.Values
    static_rows: list[Array]  # per static factor: rows of Problem.static in error order
    dynamic_rows: list[Array]  # per spline factor: rows of Problem.dynamic in error order
    static_factors: list[int]
    dynamic_factors: list[int]
    sync_cams: list[int]
    fixed_cameras: bool = False


def time_anchor(problem: Problem, state: State) -> int:
    """Camera whose sync stays fixed: the reference camera if registered, else the first one."""
    return problem.ref if problem.ref in state.poses else min(state.poses)


def spline_assignment(problem: Problem, state: State) -> tuple[Array, Array]:
    """For each dynamic observation: spline id (-1 if none covers its time) and time."""
    dyn = problem.dynamic
    t = state.times(dyn)
    sid = np.full(len(dyn), -1)
    for s, sp in state.splines.items():
        m = (dyn.object_id == state.spline_object[s]) & sp.contains(t)
        sid[m & (sid < 0)] = s
    return sid, t


def build_graph(problem: Problem, state: State, opts: BAOptions, gauge: tuple[int, int, float]) -> Graph:
    g = gtsam.NonlinearFactorGraph()
    v = gtsam.Values()
    cams = sorted(state.poses)
    anchor, second, d0 = gauge
    tanchor = time_anchor(problem, state)
    sync_cams = [c for c in cams if opts.optimise_sync and opts.use_dynamic and c != tanchor and not opts.fix_cameras]
    if opts.fix_cameras and opts.use_static:
        raise ValueError("fix_cameras is a structure-only refinement of trajectories (use_static=False)")
    for c in cams if not opts.fix_cameras else []:
        P = state.poses[c]
        v.insert(F.pose_key(c), gtsam.Pose3(gtsam.Rot3(P.R), P.t))
        v.insert(F.intr_key(c), np.asarray(state.intr[c], float))
        init = problem.cams[c]
        i0 = np.array(init.intrinsics.params)
        if init.prior == "fixed":
            sig = np.array([FIXED_F_REL * i0[0], PP_FIXED_PX, PP_FIXED_PX, FIXED_K])
        else:
            pp = opts.pp_prior_px if opts.pp_prior_px > 0 else PP_FIXED_PX
            sig = np.array([opts.f_prior_rel * i0[0], pp, pp, opts.k_prior])
        g.add(gtsam.PriorFactorVector(F.intr_key(c), i0, gtsam.noiseModel.Diagonal.Sigmas(sig)))
    if not opts.fix_cameras:
        P = state.poses[anchor]
        g.add(gtsam.PriorFactorPose3(F.pose_key(anchor), gtsam.Pose3(gtsam.Rot3(P.R), P.t),
                                     gtsam.noiseModel.Isotropic.Sigma(6, GAUGE_SIGMA)))
        g.add(F.scale_factor(second, state.poses[anchor].centre, d0, GAUGE_SIGMA * max(d0, 1e-9)))
    for c in sync_cams:
        a, b = state.sync[c]
        v.insert(F.sync_key(c), np.array([a, b]))
        a0, b0 = problem.cams[c].alpha, problem.cams[c].beta
        g.add(gtsam.PriorFactorVector(F.sync_key(c), np.array([a0, b0]),
                                      gtsam.noiseModel.Diagonal.Sigmas([opts.alpha_prior_rel * abs(a0), opts.beta_prior_s])))

    static_rows, static_factors = [], []
    if opts.use_static and len(problem.static):
        st = problem.static
        inl = state.static_inlier if state.static_inlier is not None else np.ones(len(st), bool)
        use = inl & np.isin(st.cam, cams) & np.isin(st.point_id, list(state.points))
        rows = np.flatnonzero(use)
        by_point: dict[int, list[int]] = {}
        for r in rows:
            by_point.setdefault(int(st.point_id[r]), []).append(r)
        by_sig: dict[tuple, list[int]] = {}
        for p, rs in by_point.items():
            sig = tuple(sorted(int(st.cam[r]) for r in rs))
            if len(sig) >= 2 and len(set(sig)) == len(sig):
                by_sig.setdefault(sig, []).append(p)
        for p in state.points:
            if p in by_point:
                v.insert(F.point_key(p), np.asarray(state.points[p], float))
        used_points = set()
        for sig, pts in by_sig.items():
            pts = sorted(pts)
            for i in range(0, len(pts), opts.static_chunk):
                chunk = pts[i : i + opts.static_chunk]
                obs = np.zeros((len(sig), len(chunk), 2))
                order = np.zeros((len(sig), len(chunk)), np.int64)
                for j, p in enumerate(chunk):
                    for r in by_point[p]:
                        ci = sig.index(int(st.cam[r]))
                        obs[ci, j] = st.uv[r]
                        order[ci, j] = r
                static_factors.append(g.size())
                g.add(F.static_factor(list(sig), chunk, obs, opts.robust))
                static_rows.append(order.ravel())
                used_points.update(chunk)
        # points without a complete factor (single view left) are removed from the values
        for p in list(by_point):
            if p not in used_points:
                v.erase(F.point_key(p))

    dynamic_rows, dynamic_factors = [], []
    if opts.use_dynamic and len(problem.dynamic) and state.splines:
        dyn = problem.dynamic
        sid, t = spline_assignment(problem, state)
        inl = state.dynamic_inlier if state.dynamic_inlier is not None else np.ones(len(dyn), bool)
        use = inl & (sid >= 0) & np.isin(dyn.cam, cams)
        for s, sp in state.splines.items():
            ms = use & (sid == s)
            if ms.sum() < 6 or len(np.unique(dyn.cam[ms])) < 1:
                continue  # unobserved spline: left out of this graph
            for j in range(sp.n):
                v.insert(F.ctrl_key(s, j), sp.ctrl[j])
            u = np.floor((t[ms] - sp.t0) / sp.h).clip(0, sp.n - 4).astype(int)
            chunk = u // opts.ctrl_per_factor
            rows_s = np.flatnonzero(ms)
            for c in cams:
                for ch in np.unique(chunk[dyn.cam[rows_s] == c]):
                    rows = rows_s[(dyn.cam[rows_s] == c) & (chunk == ch)]
                    first = max(0, ch * opts.ctrl_per_factor - 1)
                    last = min(sp.n - 1, ch * opts.ctrl_per_factor + opts.ctrl_per_factor + 3)
                    seg = F.SplineSegment(cam=c, spline=s, first=first, m=last - first + 1, t0=sp.t0, h=sp.h, n=sp.n,
                                          frames=dyn.frame[rows].astype(float), obs=dyn.uv[rows],
                                          sync=None if c in sync_cams else tuple(state.sync[c]),
                                          camera=(state.poses[c].R, state.poses[c].t, np.asarray(state.intr[c], float))
                                          if opts.fix_cameras else None)
                    dynamic_factors.append(g.size())
                    g.add(F.spline_factor(seg, opts.robust))
                    dynamic_rows.append(rows)
            # motion prior in overlapping chunks
            w = 1.0 / max(opts.motion_sigma, 1e-9) if opts.motion_sigma > 0 else 1e-3
            step = 10
            for first in range(0, sp.n - 2, step):
                m = min(step + 2, sp.n - first)
                if m >= 3:
                    g.add(F.motion_prior_factor(s, first, m, w))
    return Graph(g, v, static_rows, dynamic_rows, static_factors, dynamic_factors, sync_cams, opts.fix_cameras)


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


def gauss_newton(graph: gtsam.NonlinearFactorGraph, values: gtsam.Values, max_iterations: int,
                 rel_tol: float = 1e-6) -> tuple[gtsam.Values, int, bool]:
    """Gauss-Newton with backtracking (step halving) on the total error.

    GTSAM's LM creeps along the curved valleys of these problems (focal vs depth, spline time
    vs sync); plain GN steps with a line search converge in a few iterations. Returns
    (values, iterations, converged); not converged means no step could reduce the error.
    """
    err = graph.error(values)
    # cameras (pose, intrinsics, sync) eliminated last: structure first, as a Schur complement
    last = [k for k in values.keys() if chr(gtsam.Symbol(k).chr()) in "xks"]
    ordering = None
    for it in range(1, max_iterations + 1):
        try:
            lin = graph.linearize(values)
            if ordering is None:
                ordering = gtsam.Ordering.ColamdConstrainedLastGaussianFactorGraph(lin, last)
            delta = lin.optimize(ordering)
        except RuntimeError as exc:  # indeterminant linear system
            log.warning("Gauss-Newton: %s", exc)
            return values, it, False
        step, accepted = 1.0, False
        for _ in range(10):
            cand = values.retract(delta if step == 1.0 else delta.scale(step))
            e = graph.error(cand)
            if np.isfinite(e) and e <= err:
                accepted = True
                break
            step *= 0.5
        if not accepted:
            return values, it, True
        if step < 0.2:
            # the linear model is poor here (strong nonlinearity): let LM take over
            log.debug("GN %d: step %.3g, handing over to Levenberg-Marquardt", it, step)
            return cand, it, False
        rel = (err - e) / max(err, 1e-300)
        log.debug("GN %d: error %.6g -> %.6g (step %.3g)", it, err, e, step)
        values, err = cand, e
        if rel < rel_tol:
            return values, it, True
    return values, max_iterations, True


def optimise(problem: Problem, state: State, opts: BAOptions, gauge: tuple[int, int, float]) -> tuple[State, dict]:
    """One optimisation of the whole graph; returns the new state and a summary."""
    t_start = time.perf_counter()
    G = build_graph(problem, state, opts, gauge)
    err0 = G.graph.error(G.values)
    res, iters, ok = gauss_newton(G.graph, G.values, opts.max_iterations, opts.rel_tol)
    method = "gauss-newton"
    if not ok and iters < opts.max_iterations:
        params = gtsam.LevenbergMarquardtParams()
        params.setMaxIterations(opts.max_iterations - iters)
        params.setRelativeErrorTol(opts.rel_tol)
        params.setDiagonalDamping(True)
        lm = gtsam.LevenbergMarquardtOptimizer(G.graph, res, params)
        res = lm.optimize()
        iters, method = iters + lm.iterations(), "gauss-newton + levenberg-marquardt"
    info = {"error_before": err0, "error_after": G.graph.error(res), "iterations": iters, "method": method,
            "factors": G.graph.size(), "seconds": time.perf_counter() - t_start,
            "static_factors": len(G.static_factors), "spline_factors": len(G.dynamic_factors)}
    log.info("BA: %d factors, error %.4g -> %.4g in %d %s iterations, %.2f s", info["factors"], err0,
             info["error_after"], iters, method, info["seconds"])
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


def marginal_covariances(state: State) -> dict[str, Array]:
    """Marginal covariances of poses (6x6, tangent [omega, v]), intrinsics and sync from the
    last optimisation of `state` (empty if unavailable)."""
    G, res = getattr(state, "_graph", None), getattr(state, "_result", None)
    if G is None:
        return {}
    out = {}
    try:
        M = gtsam.Marginals(G.graph, res)
        for c in state.poses if not G.fixed_cameras else []:
            out[f"pose_{c}"] = M.marginalCovariance(F.pose_key(c))
            out[f"intr_{c}"] = M.marginalCovariance(F.intr_key(c))
        for c in G.sync_cams:
            out[f"sync_{c}"] = M.marginalCovariance(F.sync_key(c))
    except RuntimeError as exc:  # indeterminant system
        log.warning("marginals unavailable: %s", exc)
    return out
