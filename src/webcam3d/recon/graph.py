"""The factor graph of a bundle adjustment: `BAOptions`, and `build_graph`, which turns a
`State` into one GTSAM graph (static points + spline trajectories + cameras + intrinsics +
sync) with its batched residual rows (webcam3d.recon.batch)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache, partial

import gtsam
import numpy as np

from webcam3d.recon import factors as F
from webcam3d.recon.batch import Batch, SplineRows, StaticRows
from webcam3d.recon.problem import Problem, State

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


class _Builder:
    """The graph under construction: every factor in order (`lazy`), the factors outside the
    batch (`rest`, for fast errors), those of them that are not motion priors (`priors`), the
    linear motion priors (keys, whitened Jacobian) and the initial values."""

    def __init__(self):
        self.lazy = LazyFactorGraph()
        self.rest = gtsam.NonlinearFactorGraph()
        self.priors = gtsam.NonlinearFactorGraph()
        self.motion: list = []
        self.values = gtsam.Values()

    def add_rest(self, factor, linear: tuple | None = None) -> None:
        self.lazy.add(factor)
        self.rest.add(factor)
        if linear is None:
            self.priors.add(factor)
        else:
            self.motion.append(linear)


def _intrinsics_sigmas(init, opts: BAOptions) -> Array:
    """Prior sigmas [f, cx, cy, k] of a camera's intrinsics around its initial value."""
    i0 = np.array(init.intrinsics.params)
    if init.prior == "fixed":
        return np.array([FIXED_F_REL * i0[0], PP_FIXED_PX, PP_FIXED_PX, FIXED_K])
    pp = opts.pp_prior_px if opts.pp_prior_px > 0 else PP_FIXED_PX
    f_rel = opts.f_prior_rel
    if opts.f_prior_from_calibration and init.f_sigma_rel:
        # the calibration's own uncertainty, inflated, never tighter than 1 % nor looser than f_prior_rel
        f_rel = float(np.clip(opts.f_prior_inflation * init.f_sigma_rel, 0.01, opts.f_prior_rel))
    return np.array([f_rel * i0[0], pp, pp, opts.k_prior])


def _add_cameras(b: _Builder, problem: Problem, state: State, opts: BAOptions, gauge: tuple[int, int, float],
                 cams: list[int], sync_cams: list[int]) -> None:
    """Pose, intrinsics and sync values with their priors, the held focals and the gauge."""
    anchor, second, d0 = gauge
    for c in cams if not opts.fix_cameras else []:
        P = state.poses[c]
        b.values.insert(F.pose_key(c), gtsam.Pose3(gtsam.Rot3(P.R), P.t))
        b.values.insert(F.intr_key(c), np.asarray(state.intr[c], float))
        init = problem.cams[c]
        i0 = np.array(init.intrinsics.params)
        sig = _intrinsics_sigmas(init, opts)
        b.add_rest(gtsam.PriorFactorVector(F.intr_key(c), i0, gtsam.noiseModel.Diagonal.Sigmas(sig)))
    for c, f, rel in opts.hold_focal if not opts.fix_cameras else ():
        # focal only: the other components get sigmas so large that they carry no information
        b.add_rest(gtsam.PriorFactorVector(F.intr_key(c), np.array([f, 0.0, 0.0, 0.0]),
                                           gtsam.noiseModel.Diagonal.Sigmas([rel * f, 1e9, 1e9, 1e9])))
    if not opts.fix_cameras:
        P = state.poses[anchor]
        b.add_rest(gtsam.PriorFactorPose3(F.pose_key(anchor), gtsam.Pose3(gtsam.Rot3(P.R), P.t),
                                          gtsam.noiseModel.Isotropic.Sigma(6, GAUGE_SIGMA)))
        b.add_rest(F.scale_factor(second, state.poses[anchor].centre, d0, GAUGE_SIGMA * max(d0, 1e-9)))
    for c in sync_cams:
        a, b_ = state.sync[c]
        b.values.insert(F.sync_key(c), np.array([a, b_]))
        a0, b0 = problem.cams[c].alpha, problem.cams[c].beta
        b.add_rest(gtsam.PriorFactorVector(F.sync_key(c), np.array([a0, b0]),
                                           gtsam.noiseModel.Diagonal.Sigmas([opts.alpha_prior_rel * abs(a0),
                                                                             opts.beta_prior_s])))


def _static_rows(problem: Problem, state: State, cams: list[int]) -> Array:
    """Rows of Problem.static in the graph, sorted by point and camera: inliers of registered
    cameras on triangulated points that two distinct cameras see (a camera seeing a point
    twice keeps neither: conflict)."""
    st = problem.static
    inl = state.static_inlier if state.static_inlier is not None else np.ones(len(st), bool)
    use = inl & np.isin(st.cam, cams) & np.isin(st.point_id, list(state.points))
    rows = np.flatnonzero(use)
    pid, cam = st.point_id[rows], st.cam[rows]
    pair_u, pair_n = np.unique(np.stack([pid, cam], 1), axis=0, return_counts=True)
    conflict = set(pair_u[pair_n > 1, 0].tolist())
    views = np.bincount(pair_u[:, 0], minlength=int(st.point_id.max()) + 1)
    ok = (views[pid] >= 2) & ~np.isin(pid, list(conflict))
    rows = rows[ok]
    return rows[np.lexsort((st.cam[rows], st.point_id[rows]))]


def _add_static(b: _Builder, problem: Problem, state: State, opts: BAOptions, cams: list[int],
                batch: Batch) -> tuple[list[Array], list[int]]:
    """One factor per static point (its rows in the batch); returns (rows, factor indices)."""
    static_rows, static_factors = [], []
    if not (opts.use_static and len(problem.static)):
        return static_rows, static_factors
    st = problem.static
    rows = _static_rows(problem, state, cams)
    pids = st.point_id[rows]
    starts = np.flatnonzero(np.r_[True, pids[1:] != pids[:-1]]) if len(pids) else np.zeros(0, np.int64)
    ends = np.r_[starts[1:], len(rows)] if len(starts) else starts  # no static row left: no factor
    view = np.arange(len(rows)) - np.repeat(starts, ends - starts)
    keys = np.array([F.point_key(int(p)) for p in pids], np.int64)
    batch.static = StaticRows(st.cam[rows].astype(np.int64), keys, st.uv[rows], view)
    for a, e in zip(starts.tolist(), ends.tolist()):
        p = int(pids[a])
        b.values.insert(F.point_key(p), np.asarray(state.points[p], float))
        static_factors.append(b.lazy.size())
        b.lazy.add(partial(F.static_factor, st.cam[rows[a:e]].tolist(), [p], st.uv[rows[a:e]][:, None], opts.robust, batch,
                           (a, e)))
    static_rows = [rows]
    return static_rows, static_factors


def _spline_segments(problem: Problem, state: State, opts: BAOptions, s: int, sp, rows_s: Array, t: Array,
                     sync_cams: list[int], fixed: dict, off: int) -> list[tuple]:
    """The factors' segments of spline s: its rows rows_s cut per camera and group of
    spans_per_factor knot spans, at most max_obs_per_span rows per span (evenly spaced in
    time). Returns [(SplineSegment, rows, ctrl offset)]."""
    dyn = problem.dynamic
    segs = []
    per = max(1, opts.spans_per_factor)
    cap = opts.max_obs_per_span * per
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
    return segs


def _add_motion_priors(b: _Builder, opts: BAOptions, s: int, sp) -> None:
    """Motion prior of spline s in overlapping chunks."""
    w = 1.0 / max(opts.motion_sigma, 1e-9) if opts.motion_sigma > 0 else 1e-3
    step = 10
    for first in range(0, sp.n - 2, step):
        m = min(step + 2, sp.n - first)
        if m >= 3:
            fac = F.linear_motion_prior_factor(s, first, m, w)
            b.add_rest(fac, (list(fac.keys()), F.motion_prior_matrix(m, w)))


def _spline_rows(state: State, opts: BAOptions, segs: list[tuple], counts: Array, ctrl_keys: list[int],
                 cams: list[int], sync_cams: list[int], fixed: dict) -> SplineRows:
    """The batch's rows of every spline segment."""
    def rep(fn):
        return np.repeat(np.array([fn(sg, o) for sg, _, o in segs]), counts)

    return SplineRows(
        cam=rep(lambda sg, o: sg.cam).astype(np.int64), frame=np.concatenate([sg.frames for sg, _, _ in segs]),
        uv=np.concatenate([sg.obs for sg, _, _ in segs]), t0=rep(lambda sg, o: sg.t0),
        h=rep(lambda sg, o: sg.h), n=rep(lambda sg, o: sg.n).astype(np.int64),
        win_first=rep(lambda sg, o: sg.first).astype(np.int64), win_m=rep(lambda sg, o: sg.m).astype(np.int64),
        ctrl_off=rep(lambda sg, o: o).astype(np.int64), ctrl_keys=ctrl_keys,
        sync_var={c: c in sync_cams for c in cams}, fixed_sync={c: tuple(state.sync[c]) for c in cams},
        fixed_cam=fixed if opts.fix_cameras else {}, m_max=max(sg.m for sg, _, _ in segs))


def _add_dynamic(b: _Builder, problem: Problem, state: State, opts: BAOptions, cams: list[int], sync_cams: list[int],
                 batch: Batch) -> tuple[list[Array], list[int]]:
    """Control points and motion priors of every observed spline, one factor per camera and
    group of knot spans (their rows in the batch); returns (rows, factor indices)."""
    dynamic_rows, dynamic_factors = [], []
    if not (opts.use_dynamic and len(problem.dynamic) and state.splines):
        return dynamic_rows, dynamic_factors
    dyn = problem.dynamic
    sid, t = spline_assignment(problem, state)
    inl = state.dynamic_inlier if state.dynamic_inlier is not None else np.ones(len(dyn), bool)
    use = inl & (sid >= 0) & np.isin(dyn.cam, cams)
    fixed = {c: (state.poses[c].R, state.poses[c].t, np.asarray(state.intr[c], float)) for c in cams}
    ctrl_keys: list[int] = []
    segs = []  # (segment, rows, ctrl offset)
    for s, sp in state.splines.items():
        ms = use & (sid == s)
        if ms.sum() < 6:
            continue  # unobserved spline: left out of this graph
        off = len(ctrl_keys)
        for j in range(sp.n):
            b.values.insert(F.ctrl_key(s, j), sp.ctrl[j])
            ctrl_keys.append(F.ctrl_key(s, j))
        segs += _spline_segments(problem, state, opts, s, sp, np.flatnonzero(ms), t, sync_cams, fixed, off)
        _add_motion_priors(b, opts, s, sp)
    if segs:
        counts = np.array([len(r) for _, r, _ in segs])
        ends = np.cumsum(counts)
        for (seg, rows, _), e, nr in zip(segs, ends.tolist(), counts.tolist()):
            dynamic_factors.append(b.lazy.size())
            b.lazy.add(partial(F.spline_factor, seg, opts.robust, batch, (e - nr, e)))
            dynamic_rows.append(rows)
        batch.spline = _spline_rows(state, opts, segs, counts, ctrl_keys, cams, sync_cams, fixed)
    return dynamic_rows, dynamic_factors


def build_graph(problem: Problem, state: State, opts: BAOptions, gauge: tuple[int, int, float]) -> Graph:
    """The factor graph of `state` under `opts`; gauge (anchor camera, second camera, its
    distance from the anchor) fixes the anchor's pose and the scale."""
    b = _Builder()
    cams = sorted(state.poses)
    tanchor = time_anchor(problem, state)
    sync_cams = [c for c in cams if opts.optimise_sync and opts.use_dynamic and c != tanchor and not opts.fix_cameras]
    if opts.fix_cameras and opts.use_static:
        raise ValueError("fix_cameras is a structure-only refinement of trajectories (use_static=False)")
    _add_cameras(b, problem, state, opts, gauge, cams, sync_cams)
    batch = Batch(opts.robust)
    static_rows, static_factors = _add_static(b, problem, state, opts, cams, batch)
    dynamic_rows, dynamic_factors = _add_dynamic(b, problem, state, opts, cams, sync_cams, batch)
    return Graph(b.lazy, b.values, static_rows, dynamic_rows, static_factors, dynamic_factors, sync_cams, opts.fix_cameras,
                 batch, b.rest, b.priors, b.motion)
