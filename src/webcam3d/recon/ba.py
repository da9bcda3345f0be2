"""Bundle adjustment of a `State` as one GTSAM factor graph (static points + spline
trajectories + cameras + intrinsics + sync), with outlier flags and marginal covariances."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace
from functools import lru_cache, partial

import gtsam
import numpy as np

from webcam3d.camera import Pose
from webcam3d.recon import factors as F
from webcam3d.recon.batch import Batch, SplineRows, StaticRows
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
    f_prior_from_calibration: bool = True  # use the calibration's reported focal sigma (x f_prior_inflation) where given
    f_prior_inflation: float = 2.0
    k_prior: float = 0.2  # sigma of the distortion prior (normalised division k)
    pp_prior_px: float = 0.0  # sigma of the principal point prior; 0 = held fixed
    alpha_prior_rel: float = 0.01  # sigma of the alpha prior, fraction of alpha
    beta_prior_s: float = 2.0  # sigma of the beta prior (s)
    motion_sigma: float = 0.0  # sigma of control-point second differences (scene units); 0 = tiny default
    max_obs_per_span: int = 8  # spline observations kept per camera and knot span (evenly spaced); 0 = all
    spans_per_factor: int = 2  # knot spans per spline factor (vectorisation grain; 1 keeps the exact sparsity)
    max_iterations: int = 60
    rel_tol: float = 1e-5  # stop when the error falls by less than this fraction
    fix_cameras: bool = False  # hold poses, intrinsics and sync (structure-only refinement)
    max_work: float = 0.0  # work budget of one optimisation: million residual rows linearised, summed over LM
    # iterations (0 = none); deterministic, unlike a CPU-time budget (results must not depend on machine load)
    hold_focal: tuple = ()  # ((camera, focal px, sigma as a fraction of it), ...): an extra prior on those focals


GAUGE_SIGMA = 1e-2  # gauge priors (anchor pose, scale): any value fixes the gauge; moderate keeps GN well conditioned
PP_FIXED_PX = 1e-2  # principal point "held fixed"
FIXED_F_REL, FIXED_K = 1e-5, 1e-4  # intrinsics "held fixed"


class LazyFactorGraph:
    """The factors of a graph in order, each a GTSAM factor or a functools.partial that makes
    one; `build()` returns the NonlinearFactorGraph (made once, on first use). The sparse LM
    path (webcam3d.recon.solve) never needs the reprojection CustomFactors, only marginals and
    the GTSAM path do, so most BAs never create them."""

    def __init__(self):
        self.items: list = []
        self._graph: gtsam.NonlinearFactorGraph | None = None

    def add(self, item) -> None:
        if self._graph is not None:
            raise RuntimeError("LazyFactorGraph: add after build")
        self.items.append(item)

    def size(self) -> int:
        return len(self.items)

    def build(self) -> gtsam.NonlinearFactorGraph:
        if self._graph is None:
            g = gtsam.NonlinearFactorGraph()
            for item in self.items:
                g.add(item() if isinstance(item, partial) else item)
            self._graph = g
        return self._graph


@dataclass
class Graph:
    lazy: LazyFactorGraph
    values: gtsam.Values
    static_rows: list[Array]  # per static factor: rows of Problem.static in error order
    dynamic_rows: list[Array]  # per spline factor: rows of Problem.dynamic in error order
    static_factors: list[int]
    dynamic_factors: list[int]
    sync_cams: list[int]
    fixed_cameras: bool = False
    batch: Batch | None = None
    rest: gtsam.NonlinearFactorGraph | None = None
    priors: gtsam.NonlinearFactorGraph | None = None  # rest without the motion priors (camera-side factors)
    motion: list = field(default_factory=list)  # per linear motion prior: (keys, whitened Jacobian A), e = A x

    @property
    def graph(self) -> gtsam.NonlinearFactorGraph:
        """The whole factor graph (reprojection CustomFactors fed by the batch, and the rest)."""
        return self.lazy.build()

    @property
    def rows(self) -> int:
        """Residual rows (observations) of the static and spline factors: the size of one linearisation."""
        return int(sum(len(r) for r in self.static_rows) + sum(len(r) for r in self.dynamic_rows))


@lru_cache(maxsize=4096)
def _even_subsample(n: int, cap: int) -> Array:
    """Indices of cap evenly spaced rows out of n (rounded linspace), cached (read-only)."""
    idx = np.round(np.linspace(0, n - 1, cap)).astype(int)
    idx.flags.writeable = False
    return idx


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
    g = LazyFactorGraph()
    rest = gtsam.NonlinearFactorGraph()  # the factors outside the batch (priors), for fast errors
    priors = gtsam.NonlinearFactorGraph()
    motion: list = []
    v = gtsam.Values()

    def add_rest(factor, linear: tuple | None = None):
        g.add(factor)
        rest.add(factor)
        if linear is None:
            priors.add(factor)
        else:
            motion.append(linear)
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
            f_rel = opts.f_prior_rel
            if opts.f_prior_from_calibration and init.f_sigma_rel:
                # the calibration's own uncertainty, inflated, never tighter than 1 % nor looser than f_prior_rel
                f_rel = float(np.clip(opts.f_prior_inflation * init.f_sigma_rel, 0.01, opts.f_prior_rel))
            sig = np.array([f_rel * i0[0], pp, pp, opts.k_prior])
        add_rest(gtsam.PriorFactorVector(F.intr_key(c), i0, gtsam.noiseModel.Diagonal.Sigmas(sig)))
    for c, f, rel in opts.hold_focal if not opts.fix_cameras else ():
        # focal only: the other components get sigmas so large that they carry no information
        add_rest(gtsam.PriorFactorVector(F.intr_key(c), np.array([f, 0.0, 0.0, 0.0]),
                                         gtsam.noiseModel.Diagonal.Sigmas([rel * f, 1e9, 1e9, 1e9])))
    if not opts.fix_cameras:
        P = state.poses[anchor]
        add_rest(gtsam.PriorFactorPose3(F.pose_key(anchor), gtsam.Pose3(gtsam.Rot3(P.R), P.t),
                                     gtsam.noiseModel.Isotropic.Sigma(6, GAUGE_SIGMA)))
        add_rest(F.scale_factor(second, state.poses[anchor].centre, d0, GAUGE_SIGMA * max(d0, 1e-9)))
    for c in sync_cams:
        a, b = state.sync[c]
        v.insert(F.sync_key(c), np.array([a, b]))
        a0, b0 = problem.cams[c].alpha, problem.cams[c].beta
        add_rest(gtsam.PriorFactorVector(F.sync_key(c), np.array([a0, b0]),
                                      gtsam.noiseModel.Diagonal.Sigmas([opts.alpha_prior_rel * abs(a0), opts.beta_prior_s])))

    static_rows, static_factors = [], []
    batch = Batch(opts.robust)
    if opts.use_static and len(problem.static):
        st = problem.static
        inl = state.static_inlier if state.static_inlier is not None else np.ones(len(st), bool)
        use = inl & np.isin(st.cam, cams) & np.isin(st.point_id, list(state.points))
        rows = np.flatnonzero(use)
        # a point needs two distinct cameras; a camera seeing it twice keeps neither (conflict)
        pid, cam = st.point_id[rows], st.cam[rows]
        pair_u, pair_n = np.unique(np.stack([pid, cam], 1), axis=0, return_counts=True)
        conflict = set(pair_u[pair_n > 1, 0].tolist())
        views = np.bincount(pair_u[:, 0], minlength=int(st.point_id.max()) + 1)
        ok = (views[pid] >= 2) & ~np.isin(pid, list(conflict))
        rows = rows[ok]
        rows = rows[np.lexsort((st.cam[rows], st.point_id[rows]))]
        pids = st.point_id[rows]
        starts = np.flatnonzero(np.r_[True, pids[1:] != pids[:-1]]) if len(pids) else np.zeros(0, np.int64)
        ends = np.r_[starts[1:], len(rows)] if len(starts) else starts  # no static row left: no factor
        view = np.arange(len(rows)) - np.repeat(starts, ends - starts)
        keys = np.array([F.point_key(int(p)) for p in pids], np.int64)
        batch.static = StaticRows(st.cam[rows].astype(np.int64), keys, st.uv[rows], view)
        for a, b in zip(starts.tolist(), ends.tolist()):
            p = int(pids[a])
            v.insert(F.point_key(p), np.asarray(state.points[p], float))
            static_factors.append(g.size())
            g.add(partial(F.static_factor, st.cam[rows[a:b]].tolist(), [p], st.uv[rows[a:b]][:, None], opts.robust, batch,
                          (a, b)))
        static_rows = [rows]

    dynamic_rows, dynamic_factors = [], []
    if opts.use_dynamic and len(problem.dynamic) and state.splines:
        dyn = problem.dynamic
        sid, t = spline_assignment(problem, state)
        inl = state.dynamic_inlier if state.dynamic_inlier is not None else np.ones(len(dyn), bool)
        use = inl & (sid >= 0) & np.isin(dyn.cam, cams)
        fixed = {c: (state.poses[c].R, state.poses[c].t, np.asarray(state.intr[c], float)) for c in cams}
        ctrl_keys: list[int] = []
        segs = []  # (segment, rows, ctrl offset)
        per = max(1, opts.spans_per_factor)
        cap = opts.max_obs_per_span * per
        for s, sp in state.splines.items():
            ms = use & (sid == s)
            if ms.sum() < 6:
                continue  # unobserved spline: left out of this graph
            off = len(ctrl_keys)
            for j in range(sp.n):
                v.insert(F.ctrl_key(s, j), sp.ctrl[j])
                ctrl_keys.append(F.ctrl_key(s, j))
            rows_s = np.flatnonzero(ms)
            grp = np.floor((t[rows_s] - sp.t0) / sp.h).clip(0, sp.n - 4).astype(int) // per
            order = np.lexsort((dyn.frame[rows_s], grp, dyn.cam[rows_s]))
            rows_s, grp = rows_s[order], grp[order]
            cam_s = dyn.cam[rows_s]
            cut = np.flatnonzero((cam_s[1:] != cam_s[:-1]) | (grp[1:] != grp[:-1])) + 1
            for a, b in zip(np.r_[0, cut].tolist(), np.r_[cut, len(rows_s)].tolist()):
                rows = rows_s[a:b]
                if cap and len(rows) > cap:  # evenly spaced in time (rows are sorted by frame)
                    rows = rows[_even_subsample(len(rows), cap)]
                c, u = int(cam_s[a]), int(grp[a]) * per
                # the spans' control points plus one span either side: sync may move times
                first = max(0, u - 1)
                last = min(sp.n - 1, u + per + 3)
                segs.append((F.SplineSegment(cam=c, spline=s, first=first, m=last - first + 1, t0=sp.t0, h=sp.h,
                                             n=sp.n, frames=dyn.frame[rows].astype(float), obs=dyn.uv[rows],
                                             sync=None if c in sync_cams else tuple(state.sync[c]),
                                             camera=fixed[c] if opts.fix_cameras else None), rows, off))
            # motion prior in overlapping chunks
            w = 1.0 / max(opts.motion_sigma, 1e-9) if opts.motion_sigma > 0 else 1e-3
            step = 10
            for first in range(0, sp.n - 2, step):
                m = min(step + 2, sp.n - first)
                if m >= 3:
                    fac = F.linear_motion_prior_factor(s, first, m, w)
                    add_rest(fac, (list(fac.keys()), F.motion_prior_matrix(m, w)))
        if segs:
            counts = np.array([len(r) for _, r, _ in segs])
            ends = np.cumsum(counts)
            for (seg, rows, _), e, nr in zip(segs, ends.tolist(), counts.tolist()):
                dynamic_factors.append(g.size())
                g.add(partial(F.spline_factor, seg, opts.robust, batch, (e - nr, e)))
                dynamic_rows.append(rows)

            def rep(fn):
                return np.repeat(np.array([fn(sg, o) for sg, _, o in segs]), counts)

            batch.spline = SplineRows(
                cam=rep(lambda sg, o: sg.cam).astype(np.int64), frame=np.concatenate([sg.frames for sg, _, _ in segs]),
                uv=np.concatenate([sg.obs for sg, _, _ in segs]), t0=rep(lambda sg, o: sg.t0),
                h=rep(lambda sg, o: sg.h), n=rep(lambda sg, o: sg.n).astype(np.int64),
                win_first=rep(lambda sg, o: sg.first).astype(np.int64), win_m=rep(lambda sg, o: sg.m).astype(np.int64),
                ctrl_off=rep(lambda sg, o: o).astype(np.int64), ctrl_keys=ctrl_keys,
                sync_var={c: c in sync_cams for c in cams}, fixed_sync={c: tuple(state.sync[c]) for c in cams},
                fixed_cam=fixed if opts.fix_cameras else {}, m_max=max(sg.m for sg, _, _ in segs))
    return Graph(g, v, static_rows, dynamic_rows, static_factors, dynamic_factors, sync_cams, opts.fix_cameras, batch, rest,
                 priors, motion)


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


def _damping(lin: gtsam.GaussianFactorGraph, dims: dict[int, list[int]], diag: dict[int, Array], lam: float,
             floor: float) -> gtsam.GaussianFactorGraph:
    """lin plus Marquardt damping lam * diag(J^T J) (floored) on every variable; dims maps a
    dimension to the keys of that dimension, damped three per factor (fewer Python-built
    factors)."""
    damped = gtsam.GaussianFactorGraph()
    damped.push_back(lin)  # shares lin's factors (they are not modified): no deep copy
    for dim, keys in dims.items():
        K = len(keys)
        D = np.array([diag[k] if k in diag else np.zeros(dim) for k in keys]).reshape(K, dim)
        D = np.sqrt(lam * np.maximum(D, floor))
        G = -(-K // 3)
        Z = np.zeros((3 * G, 3 * dim, dim))
        j = np.arange(K) % 3
        i = np.arange(dim)
        Z[np.arange(K)[:, None], j[:, None] * dim + i[None], i[None]] = D
        b3 = np.zeros(3 * dim)
        for g in range(K // 3):
            k = 3 * g
            damped.add(gtsam.JacobianFactor(keys[k], Z[k], keys[k + 1], Z[k + 1], keys[k + 2], Z[k + 2], b3, _UNIT[3 * dim]))
        for k in range(3 * (K // 3), K):
            damped.add(gtsam.JacobianFactor(keys[k], Z[k, (k % 3) * dim : (k % 3 + 1) * dim], np.zeros(dim), _UNIT[dim]))
    return damped


_UNIT = {d: gtsam.noiseModel.Unit.Create(d) for d in range(1, 19)}


def _value_vector(values: gtsam.Values, k: int) -> Array:
    c = chr(gtsam.Symbol(k).chr())
    return values.atPoint3(k) if c in "pc" else values.atVector(k)


def _evaluate(G: "Graph", values: gtsam.Values, jac: bool) -> float:
    """Arm G's batch at `values` and return the graph error there (= G.graph.error(values))."""
    G.batch.evaluate(values, jac)
    return G.batch.error() + G.rest.error(values)


def levenberg_marquardt(G: "Graph", values: gtsam.Values, max_iterations: int, rel_tol: float = 1e-4,
                        lam0: float = 1e-4, max_work: float = 0.0, solver: str = "") -> tuple[gtsam.Values, int, bool]:
    """Levenberg-Marquardt (Marquardt scaling, Nielsen's damping update) with the batched
    linearisation of `G.batch`.

    solver "sparse" (the default, LINEAR_SOLVER) assembles the normal equations from the batch
    in numpy and solves them by a Schur complement on the cameras with a banded Cholesky of the
    points (webcam3d.recon.solve); "gtsam" linearises the
    graph with GTSAM and uses its sparse elimination, cameras eliminated last (a Schur
    complement on the cameras). Both solve the same damped system (to rounding); a graph the
    sparse path does not support takes GTSAM's.

    Stops when an accepted step lowers the error by less than rel_tol (relative), when no
    damping gives a lower error, after max_iterations linearisations, or (max_work > 0) once
    iterations x residual rows reach max_work million (a budget that, unlike CPU time, gives
    the same result on a loaded machine). Returns (values, iterations, converged).
    """
    from webcam3d.recon.solve import NormalEquations

    rows = G.rows
    err = _evaluate(G, values, False)
    normal = None
    if (solver or LINEAR_SOLVER) == "sparse" and G.priors is not None:
        normal = NormalEquations(G, values)
        if not normal.supported:
            normal = None
    last = [k for k in values.keys() if chr(gtsam.Symbol(k).chr()) in "xks"]
    dims: dict[int, list[int]] = {}
    for k in values.keys() if normal is None else []:
        dims.setdefault(6 if chr(gtsam.Symbol(k).chr()) == "x" else len(np.atleast_1d(_value_vector(values, k))), []).append(k)
    ordering = None
    lam, nu = lam0, 2.0
    for it in range(1, max_iterations + 1):
        _evaluate(G, values, True)
        if normal is not None:
            normal.assemble(values)
        else:
            lin = G.graph.linearize(values)
            if ordering is None:
                ordering = gtsam.Ordering.ColamdConstrainedLastGaussianFactorGraph(lin, last) if last \
                    else gtsam.Ordering.ColamdGaussianFactorGraph(lin)
        diag = G.batch.diag
        floor = 1e-9 * max(G.batch.diag_max, 1.0)
        accepted = False
        for _ in range(12):
            try:
                if normal is not None:
                    delta, pred = normal.solve(lam, diag, floor)
                else:
                    delta = _damping(lin, dims, diag, lam, floor).optimize(ordering)
                    pred = err - lin.error(delta)
            except RuntimeError as exc:  # indeterminant linear system: more damping
                log.debug("LM %d: %s", it, exc)
                lam, nu = lam * nu, nu * 2
                continue
            cand = values.retract(delta)
            e = _evaluate(G, cand, False)
            rho = (err - e) / pred if pred > 0 else -1.0
            if np.isfinite(e) and e < err and rho > 0:
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                accepted = True
                break
            lam, nu = lam * nu, nu * 2
        if not accepted:
            _evaluate(G, values, False)
            return values, it, True
        rel = (err - e) / max(err, 1e-300)
        log.debug("LM %d: error %.6g -> %.6g (lambda %.3g)", it, err, e, lam)
        values, err = cand, e
        if rel < rel_tol:
            return values, it, True
        if max_work > 0 and it * rows >= max_work * 1e6:
            return values, it, False
    return values, max_iterations, False


LINEAR_SOLVER = "sparse"  # levenberg_marquardt's default: "sparse" (webcam3d.recon.solve) or "gtsam"


def optimise(problem: Problem, state: State, opts: BAOptions, gauge: tuple[int, int, float]) -> tuple[State, dict]:
    """One optimisation of the whole graph; returns the new state and a summary."""
    t_start, c_start = time.perf_counter(), time.process_time()
    G = build_graph(problem, state, opts, gauge)
    t_build = time.perf_counter() - t_start
    err0 = _evaluate(G, G.values, False)
    res, iters, ok = levenberg_marquardt(G, G.values, opts.max_iterations, opts.rel_tol, max_work=opts.max_work)
    info = {"error_before": err0, "error_after": _evaluate(G, res, False), "iterations": iters,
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


def _marginals(state: State) -> gtsam.Marginals:
    """GTSAM Marginals of the last optimisation of `state` (raises RuntimeError where the
    system is indeterminant), computed once per optimisation: marginal_covariances and
    relative_pose_sigmas share them (each costs a full linearisation and a factorisation)."""
    G, res = state._graph, state._result
    cached = getattr(state, "_marginals_of", None)
    if cached is None or cached[0] is not G or cached[1] is not res:
        _evaluate(G, res, True)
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
        _evaluate(G, res, True)  # the graph's callbacks read the batch armed at res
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
