"""Incremental reconstruction: initial pair, essential matrix, triangulation, spline fits,
PnP registration of further cameras, repeated bundle adjustment with outlier rejection."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace

import numpy as np

from webcam3d.camera import Pose
from webcam3d.recon import family
from webcam3d.recon import geometry as geo
from webcam3d.recon import planes
from webcam3d.recon.ba import (BAOptions, marginal_covariances, optimise, reject_outliers, relative_pose_sigmas,
                               residuals)
from webcam3d.recon.factors import Robust
from webcam3d.recon.problem import Problem, State
from webcam3d.recon.spline import fit_spline

log = logging.getLogger(__name__)
Array = np.ndarray

SETTINGS = {
    # name: (use static, use dynamic, optimise sync)
    "SO": (True, False, False),
    "DO": (False, True, True),
    "SD_un": (True, True, False),
    "SD_sc": (True, True, True),
}


class InitError(RuntimeError):
    """Nothing could be initialised; the message is the reason."""


@dataclass(frozen=True)
class ReconOptions:
    setting: str = "SD_sc"
    estimator: str = "magsac"
    knot_spacing_s: float = 0.5
    gap_split_s: float = 3.0  # split a trajectory where no two cameras see it for this long
    interp_max_gap_s: float = 0.25  # interpolate 2D tracks only across gaps this short
    motion_sigma_rel: float = 0.02  # motion prior sigma, fraction of the mean camera-scene distance
    init_thr_px: float = 2.0  # essential / PnP inlier threshold
    outlier_px: float = 4.0  # observations above this after BA are rejected
    min_init_corr: int = 15
    min_register: int = 12
    ba_rounds: int = 3
    max_iterations: int = 30
    local_iterations: int = 5  # LM iteration cap of the intermediate BAs (after each registration)
    rel_tol: float = 1e-3  # intermediate BAs stop when a step lowers the error by less than this fraction
    final_rel_tol: float = 1e-5  # the final BA rounds of SO (focal and depth trade off along a flat valley)
    final_rel_tol_dynamic: float = 1e-3  # ... of settings with trajectories (tighter let the focal drift on oracle DO)
    final_max_iterations: int = 100
    final_work: float = 0.5  # work budget of each final BA round (ba.BAOptions.max_work, million row-iterations; ~8 s CPU here)
    max_obs_per_span: int = 8
    sigma_px: float = 1.0
    loss: str = "huber"
    loss_scale: float = 2.0
    f_prior_rel: float = 0.2
    f_prior_from_calibration: bool = True  # focal prior sigma from the calibration's f_std (x inflation) where it gives one
    f_prior_inflation: float = 2.0
    k_prior: float = 0.2
    pp_prior_px: float = 0.0
    init_fit_tol: float = 1.25  # relative-pose hypotheses within this factor of the best Sampson median compete
    ambiguity_cheirality_margin: float = 0.05  # ... and as many points in front (within this fraction): ambiguous
    object_min_inlier_frac: float = 0.9  # an associated object with fewer observations within outlier_px is dropped
    object_max_median_px: float = 1.0  # ... or with a larger median error (and > 2 x the median of all objects)
    ambiguity_fit_margin: float = 0.05  # both grown to the end; one wins if its fit_score is this much smaller
    sanity_max_e_cp_px: float = 10.0  # mean control-point error above this: failed
    sanity_max_e_traj_px: float = 5.0  # median trajectory reprojection error above this: failed
    sanity_min_front: float = 0.9  # fraction of structure in front of the cameras that see it, below: failed
    sanity_max_scene_baseline: float = 1.0e4  # median scene distance / largest baseline above this: failed
    sanity_max_focal_sigmas: float = 4.0  # a focal this many prior sigmas from its calibration: unreliable
    sanity_max_tdir_sigma_deg: float = 3.0  # translation-direction 1-sigma (BA marginals) above this: pose not determined, unreliable
    sanity_max_focal_sigma_rel: float = 0.075  # focal 1-sigma (BA marginals, fraction) above this: focal not determined, unreliable
    optimise_sync: bool | None = None  # None: as the setting says
    plane_prior: bool = True  # SD settings: trajectory plane parallel/perpendicular to dominant static planes; SO, DO: focal observability probe
    plane_prior_sigma_deg: float = 1.0  # how far ground and walls are believed to be from level / plumb
    plane_prior_max_dev_deg: float = 15.0  # a static plane this close to parallel (perpendicular) is taken as such
    plane_prior_thr_rel: float = 0.005  # plane inlier threshold, fraction of the scene distance
    plane_prior_step: float = 0.05  # first focal probe step (relative)
    plane_prior_max_iter: int = 4  # probe rounds of the focal search
    plane_prior_work: float = 0.2  # work budget of each probe BA (million row-iterations; ~3 s CPU here)
    plane_prior_probe_obs_per_span: int = 3  # trajectory observations per camera and knot span in the probe BAs
    plane_prior_max_residual_deg: float = 2.0  # relation still violated by more after the search: not met (state kept, unreliable)
    plane_prior_max_change: float = 0.4  # the focal search goes at most this far (log-relative) from the BA's focal
    plane_prior_stop_change: float = 0.6  # ... and stops at once (not met) when the probes predict a minimiser beyond this
    plane_prior_max_sigma_rel: float = 0.05  # focal 1-sigma after the search above this: unreliable (prior not decisive)
    plane_prior_min_cost_rise: float = 0.01  # BA cost rising less (of itself) over +-10 % focal (curvature): flat valley, focal unobservable
    plane_prior_min_aspect: float = 0.2  # trajectories whose cross-line spread is below this fraction of their length: collinear, no plane
    seed: int = 0

    @property
    def flags(self) -> tuple[bool, bool, bool]:
        if self.setting not in SETTINGS:
            raise ValueError(f"unknown setting {self.setting!r} (one of {list(SETTINGS)})")
        s, d, y = SETTINGS[self.setting]
        return s, d, y if self.optimise_sync is None else self.optimise_sync

    def ba(self, **kw) -> BAOptions:
        s, d, y = self.flags
        base = dict(use_static=s, use_dynamic=d, optimise_sync=y, robust=Robust(self.sigma_px, self.loss, self.loss_scale),
                    f_prior_rel=self.f_prior_rel, f_prior_from_calibration=self.f_prior_from_calibration,
                    f_prior_inflation=self.f_prior_inflation, k_prior=self.k_prior, pp_prior_px=self.pp_prior_px,
                    max_iterations=self.max_iterations, rel_tol=self.rel_tol, max_obs_per_span=self.max_obs_per_span)
        base.update(kw)
        return BAOptions(**base)


@dataclass
class Result:
    state: State
    info: dict = field(default_factory=dict)


# ---------------------------------------------------------------- correspondences
class Tracks2D:
    """Per (object, camera) sorted 2D tracks of the dynamic observations, for interpolation."""

    def __init__(self, problem: Problem, max_gap_s: float):
        dyn = problem.dynamic
        self.tracks: dict[tuple[int, int], tuple[Array, Array, Array]] = {}
        self.gap = {c: max(1.01, max_gap_s * problem.cams[c].fps) for c in range(len(problem.cams))}
        for key in set(zip(dyn.object_id.tolist(), dyn.cam.tolist())):
            rows = np.flatnonzero((dyn.object_id == key[0]) & (dyn.cam == key[1]))
            rows = rows[np.argsort(dyn.frame[rows])]
            self.tracks[key] = (dyn.frame[rows].astype(float), dyn.uv[rows], rows)

    def at_times(self, obj: int, cam: int, t: Array, sync: tuple[float, float], inlier: Array | None = None) -> Array:
        """Interpolated distorted pixels [Q x 2] of object `obj` in camera `cam` at reference times t."""
        if (obj, cam) not in self.tracks:
            return np.full((len(t), 2), np.nan)
        fr, uv, rows = self.tracks[(obj, cam)]
        if inlier is not None:
            keep = inlier[rows]
            fr, uv = fr[keep], uv[keep]
        a, b = sync
        return geo.interpolate_track(fr, uv, (np.asarray(t) - b) / a, self.gap[cam])


def dynamic_pair_correspondences(problem: Problem, tracks: Tracks2D, a: int, b: int,
                                 sync: dict[int, tuple[float, float]]) -> tuple[Array, Array]:
    """Synchronised correspondences: observations of a with b's track interpolated at their times."""
    dyn = problem.dynamic
    xa, xb = [], []
    for obj in np.unique(dyn.object_id[dyn.cam == a]):
        if (obj, b) not in tracks.tracks:
            continue
        fr, uv, _ = tracks.tracks[(int(obj), a)]
        t = sync[a][0] * fr + sync[a][1]
        ub = tracks.at_times(int(obj), b, t, sync[b])
        ok = np.isfinite(ub).all(1)
        xa.append(uv[ok])
        xb.append(ub[ok])
    if not xa:
        return np.zeros((0, 2)), np.zeros((0, 2))
    return np.concatenate(xa), np.concatenate(xb)


def static_pair_correspondences(problem: Problem, a: int, b: int) -> tuple[Array, Array, Array]:
    """(point ids, uv in a, uv in b) of static tracks seen by both cameras."""
    st = problem.static
    ma, mb = st.cam == a, st.cam == b
    pa = dict(zip(st.point_id[ma].tolist(), st.uv[ma]))
    pb = dict(zip(st.point_id[mb].tolist(), st.uv[mb]))
    common = sorted(set(pa) & set(pb))
    if not common:
        return np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2))
    return np.array(common), np.array([pa[p] for p in common]), np.array([pb[p] for p in common])


# ---------------------------------------------------------------- structure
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


# ---------------------------------------------------------------- main loop
def choose_initial_pair(problem: Problem, tracks: Tracks2D, opts: ReconOptions) -> tuple[int, int, str, int]:
    use_s, use_d, _ = opts.flags
    sync0 = {i: (c.alpha, c.beta) for i, c in enumerate(problem.cams)}
    best = (-1, -1, "", 0)
    C = len(problem.cams)
    for a in range(C):
        for b in range(a + 1, C):
            ns = len(static_pair_correspondences(problem, a, b)[0]) if use_s else 0
            nd = len(dynamic_pair_correspondences(problem, tracks, a, b, sync0)[0]) if use_d else 0
            # static-only: most matches; dynamic settings: largest temporal overlap
            score = ns if not use_d else (nd if nd >= opts.min_init_corr else ns * 1e-6)
            if score > best[3] and ns + nd >= opts.min_init_corr:
                best = (a, b, "static" if not use_d else ("dynamic" if nd >= opts.min_init_corr else "static"), score)
    return best


def initialise(problem: Problem, tracks: Tracks2D, opts: ReconOptions) -> tuple[State, tuple[int, int, float], dict]:
    use_s, use_d, _ = opts.flags
    if use_s and not len(problem.static) and not use_d:
        raise InitError("no static correspondences (verified matches) for a static-only reconstruction")
    if use_d and not use_s and not len(problem.dynamic):
        raise InitError("no associated trajectories for a dynamic-only reconstruction")
    a, b, kind, score = choose_initial_pair(problem, tracks, opts)
    if a < 0:
        raise InitError(f"no camera pair has {opts.min_init_corr} correspondences for setting {opts.setting}")
    sync0 = {i: (c.alpha, c.beta) for i, c in enumerate(problem.cams)}
    intr = {i: np.array(c.intrinsics.params, float) for i, c in enumerate(problem.cams)}
    xa_l, xb_l = [], []
    if use_s:
        _, ua, ub = static_pair_correspondences(problem, a, b)
        xa_l.append(ua)
        xb_l.append(ub)
    if use_d:
        ua, ub = dynamic_pair_correspondences(problem, tracks, a, b, sync0)
        xa_l.append(ua)
        xb_l.append(ub)
    ua, ub = np.concatenate(xa_l), np.concatenate(xb_l)
    xa, xb = geo.to_normalized(intr[a], ua), geo.to_normalized(intr[b], ub)
    ok = np.isfinite(xa).all(1) & np.isfinite(xb).all(1)
    fmean = 0.5 * (intr[a][0] + intr[b][0])
    thr = opts.init_thr_px / fmean
    try:
        cands, _ = geo.relative_pose_candidates(xa[ok], xb[ok], thr, opts.estimator, opts.seed)
    except ValueError as exc:
        raise InitError(f"initial pair {problem.names[a]}-{problem.names[b]}: {exc}") from exc
    chosen, rival = geo.choose_relative_pose(cands, opts.init_fit_tol, opts.ambiguity_cheirality_margin)
    b_from_a = chosen["pose"]
    za, zb = geo.two_view_depths(b_from_a, xa[ok], xb[ok])
    inl = (geo.sampson_normalized(b_from_a, xa[ok], xb[ok]) < thr) & (za > 0) & (zb > 0)
    if inl.sum() < opts.min_init_corr:
        raise InitError(f"initial pair {problem.names[a]}-{problem.names[b]}: only {int(inl.sum())} essential-matrix "
                        f"inliers (need {opts.min_init_corr})")
    state = State(poses={a: Pose(), b: b_from_a}, intr=intr, sync=sync0,
                  static_inlier=np.ones(len(problem.static), bool), dynamic_inlier=np.ones(len(problem.dynamic), bool))
    info = {"initial_pair": [problem.names[a], problem.names[b]], "initial_kind": kind,
            "initial_correspondences": int(ok.sum()), "initial_inliers": int(inl.sum()),
            "initial_candidates": [{"sampson_median_px": c["sampson_median"] * fmean, "cheirality": c["cheirality"],
                                    "inliers": c["inliers"], "quat_wxyz": list(c["pose"].quat_wxyz),
                                    "t": list(c["pose"].t), "chosen": c is chosen} for c in cands]}
    if rival is not None:
        info["_rival_pose"] = rival["pose"]
        info["ambiguous"] = (f"initial pair {problem.names[a]}-{problem.names[b]}: two distinct relative poses fit "
                             f"equally well (Sampson median {chosen['sampson_median'] * fmean:.3g} / "
                             f"{rival['sampson_median'] * fmean:.3g} px) with {chosen['cheirality']:.0%} / "
                             f"{rival['cheirality']:.0%} of the correspondences in front of both cameras")
    return state, (a, b, 1.0), info


def _refresh_structure(problem: Problem, state: State, tracks: Tracks2D, opts: ReconOptions, thr: float) -> None:
    use_s, use_d, _ = opts.flags
    if use_s:
        triangulate_static(problem, state, thr)
    if use_d or True:
        samples = triangulate_trajectories(problem, state, tracks, opts, thr)
        state.splines, state.spline_object = fit_trajectory_splines(samples, opts, scene_scale(state))


def _ba_rounds(problem: Problem, state: State, opts: ReconOptions, gauge, rounds: int, infos: list,
               final: bool = False) -> State:
    """BA + outlier rejection rounds; intermediate ones (final=False) stop early (as local BA
    in incremental SfM does), the final ones converge to opts' tolerance."""
    scale = scene_scale(state)
    bo = opts.ba(motion_sigma=opts.motion_sigma_rel * scale)
    if not final:
        bo = replace(bo, max_iterations=min(bo.max_iterations, opts.local_iterations), rel_tol=max(bo.rel_tol, 1e-3))
    else:
        tol = opts.final_rel_tol_dynamic if opts.flags[1] else opts.final_rel_tol
        bo = replace(bo, max_iterations=opts.final_max_iterations, rel_tol=tol, max_work=opts.final_work)
    for r in range(rounds):
        state, info = optimise(problem, state, bo, gauge)
        # loose first, then tight
        thr = opts.outlier_px * (2.0 if r == 0 and rounds > 1 else 1.0)
        state, n = reject_outliers(problem, state, thr, bo)
        info["rejected"] = n
        infos.append(info)
        if n == 0 and r > 0:
            break
    return state


def register_next(problem: Problem, state: State, opts: ReconOptions) -> int | None:
    """PnP-register the unregistered camera with the most 2D-3D inliers; None if none can be."""
    use_s, use_d, _ = opts.flags
    best = (None, 0, None)
    for c in range(len(problem.cams)):
        if c in state.poses:
            continue
        X_l, uv_l = [], []
        if use_s and len(problem.static):
            st = problem.static
            m = np.flatnonzero((st.cam == c) & np.isin(st.point_id, list(state.points)))
            if len(m):
                X_l.append(np.array([state.points[int(p)] for p in st.point_id[m]]))
                uv_l.append(st.uv[m])
        if use_d and state.splines:
            dyn = problem.dynamic
            t = state.sync[c][0] * dyn.frame + state.sync[c][1]
            for s, sp in state.splines.items():
                m = (dyn.cam == c) & (dyn.object_id == state.spline_object[s]) & sp.contains(t)
                if m.any():
                    X_l.append(sp.evaluate(t[m]))
                    uv_l.append(dyn.uv[m])
        if not X_l:
            continue
        X, uv = np.concatenate(X_l), np.concatenate(uv_l)
        xu = geo.to_normalized(state.intr[c], uv)
        res = geo.pnp(X, xu, opts.init_thr_px * 2 / state.intr[c][0], opts.seed)
        if res is not None and res[1].sum() > best[1]:
            best = (c, int(res[1].sum()), res[0])
    if best[0] is None or best[1] < opts.min_register:
        return None
    state.poses[best[0]] = best[2]
    log.info("registered %s with %d PnP inliers", problem.names[best[0]], best[1])
    return best[0]


def _grow(problem: Problem, state: State, tracks: Tracks2D, opts: ReconOptions, gauge,
          info: dict) -> tuple[State, list, list, list]:
    """From an initial pair to the final BA: structure, BA rounds, PnP registrations,
    rejection of inconsistent objects. Returns (state, BA infos, registration order, dropped
    object ids)."""
    thr = opts.outlier_px * 2
    _refresh_structure(problem, state, tracks, opts, thr)
    use_s, use_d, _ = opts.flags
    if (use_s and len(state.points) < 8 and not use_d) or (use_d and not use_s and not state.splines):
        raise InitError(f"initial pair {info['initial_pair']}: too little structure triangulated "
                        f"({len(state.points)} points, {len(state.splines)} trajectories)")
    ba_infos: list = []
    state = _ba_rounds(problem, state, opts, gauge, 2, ba_infos)
    order = [problem.names[c] for c in state.poses]
    while len(state.poses) < len(problem.cams):
        c = register_next(problem, state, opts)
        if c is None:
            break
        order.append(problem.names[c])
        _refresh_structure(problem, state, tracks, opts, thr)
        state = _ba_rounds(problem, state, opts, gauge, 2, ba_infos)
    dropped = reject_inconsistent_objects(problem, state, opts) if use_d else []
    if use_d and not use_s and not state.splines:
        raise InitError(f"no trajectory left: {len(dropped)} associated objects dropped as inconsistent, nothing to "
                        "reconstruct from")
    # final BA rounds over everything (structure was last triangulated with all cameras;
    # outlier flags are kept: resetting them re-admits gross outliers into a converged graph)
    state = _ba_rounds(problem, state, opts, gauge, opts.ba_rounds, ba_infos, final=True)
    return state, ba_infos, order, dropped


def reject_inconsistent_objects(problem: Problem, state: State, opts: ReconOptions) -> list[int]:
    """Drop associated objects whose observations do not fit one 3D trajectory: fewer than
    object_min_inlier_frac of their spline-covered observations within outlier_px, or a median
    reprojection error above max(object_max_median_px, 2 x the median over all objects). Such
    objects are (mostly) track pairs that synchronisation associated wrongly (two different
    pedestrians); their triangulated trajectories are garbage in 3D even though the splines
    fit the surviving samples. Their observations are flagged as outliers and their splines
    removed. Returns the dropped object ids."""
    if not state.splines or opts.object_min_inlier_frac <= 0:
        return []
    _, ed = residuals(problem, state)
    dyn = problem.dynamic
    inl = state.dynamic_inlier if state.dynamic_inlier is not None else np.ones(len(dyn), bool)
    covered = ~np.isnan(ed)
    if not covered.any():
        return []
    objects = np.unique(dyn.object_id[covered])
    if len(objects) < 2:
        return []  # a single object (a drone): nothing to tell a wrong association from noisy tracks
    limit = max(opts.object_max_median_px, 2.0 * float(np.median(ed[covered & inl])))
    dropped = []
    for obj in objects:
        e = ed[covered & (dyn.object_id == obj)]
        if np.mean(e < opts.outlier_px) < opts.object_min_inlier_frac or np.median(e) > limit:
            dropped.append(int(obj))
    if dropped:
        state.dynamic_inlier = inl & ~np.isin(dyn.object_id, dropped)
        for sid in [k for k, o in state.spline_object.items() if o in dropped]:
            del state.splines[sid], state.spline_object[sid]
    return dropped


def probe_cost_rise(x: Array, E: Array, sigma: float, max_ratio: float = 1e3, centre_is_minimum: bool = False,
                    min_tol: float = 0.01) -> tuple[float, int]:
    """Relative rise of the BA cost over a 10 % focal change, from probe BAs at log-focal
    offsets x (shape (3,), the middle one 0) with final costs E (shape (3,)).

    A probe whose cost exceeds max_ratio times the middle one diverged (its start, moved along
    the focal family, did not converge) and says nothing about the valley: it is dropped, and
    the rise comes from the other side alone, (E_s - E_0) / E_0 * (0.1 / s)^2, which equals the
    parabola's for a minimum at 0. Returns (rise, number of diverged probes); rise is nan when
    both sides diverged (observability unknown).

    centre_is_minimum (static only: the middle probe is the converged free-focal BA on the same
    observations): a parabola through the three probes whose minimum lies more than min_tol
    of E_mid below E_mid contradicts that; the costlier side probe then converged into another
    basin (newyork single-magsac-SO: 12265 against 25.6) and is dropped like a diverged one."""
    x, E = np.asarray(x, float), np.asarray(E, float)
    mid = int(np.argmin(np.abs(x)))
    ok = np.isfinite(E) & (E <= max_ratio * E[mid])
    if centre_is_minimum and ok.all() and len(x) == 3:
        a, b, c = np.polyfit(x, E, 2)
        lowest = c - b * b / (4 * a) if a > 0 else -np.inf
        if lowest < (1 - min_tol) * E[mid]:
            side = [i for i in range(len(x)) if i != mid]
            ok[max(side, key=lambda i: E[i])] = False
    n_diverged = int((~ok).sum())
    if ok.all():
        _, _, fit = planes.combine(x, E, None, sigma)
        return float(0.5 * fit["cost_curvature"] * 0.1**2 / max(E.min(), 1e-12)), 0
    side = [i for i in range(len(x)) if i != mid and ok[i]]
    if not ok[mid] or not side:
        return float("nan"), n_diverged
    i = side[0]
    return float((E[i] - E[mid]) / max(E[mid], 1e-12) * (0.1 / abs(x[i])) ** 2), n_diverged


def plane_prior(problem: Problem, state: State, opts: ReconOptions, gauge) -> tuple[State, dict]:
    """Resolve the focal/structure family of a near-degenerate reconstruction with the
    ground-plane prior (webcam3d.recon.planes): the trajectory plane is parallel or
    perpendicular to the dominant static planes, within plane_prior_sigma_deg.

    The focal of the gauge's anchor camera parametrises the family. Each probe moves the
    reconstruction to a member with that focal (webcam3d.recon.family.transfer) and polishes
    it by a BA with that focal held (everything else free, outlier flags kept); it gives the
    BA cost E and the deviation d from the relation. The minimiser of E + 0.5 |d|^2 / sigma^2
    (planes.combine on the three probes nearest the centre, re-centred until it moves < 0.5 %)
    is kept, with a final BA whose anchor focal prior has the combined 1-sigma. Where E is well
    curved (a well-posed pair) it dominates and the focal hardly moves; on a flat valley the
    relation alone decides.

    "Flat" is measured by the cost's curvature: moving the focal by 10 % raises the cost by
    less than plane_prior_min_cost_rise of itself (`cost_rise_rel`). Without a relation, E is
    still probed at +-plane_prior_step * 2: the record then says whether the focal is
    observable at all (`focal_observable`).
    Returns (state, record); record["applied"] says whether the state changed."""
    t0, c0 = time.perf_counter(), time.process_time()
    use_s, use_d, _ = opts.flags
    if len(state.poses) < 2 or not (state.points or state.splines):
        return state, {"applied": False, "reason": "fewer than 2 cameras or no structure"}
    if all(problem.cams[c].prior == "fixed" for c in state.poses):  # probe BAs would only hold what is held
        return state, {"applied": False, "reason": "intrinsics held fixed: no focal to resolve or probe"}
    scale = scene_scale(state)
    if use_s and use_d and state.splines:
        rel, why = planes.find_relation(state, scale, opts.plane_prior_thr_rel, max_dev_deg=opts.plane_prior_max_dev_deg,
                                        seed=opts.seed, min_aspect=opts.plane_prior_min_aspect)
    elif use_d:
        rel, why = None, "no static points in the BA (dynamic only)"
    else:
        rel, why = None, "no trajectories in the BA (static only)"
    cam = gauge[0]
    sigma = np.radians(opts.plane_prior_sigma_deg)
    bo = replace(opts.ba(motion_sigma=opts.motion_sigma_rel * scale), max_iterations=opts.final_max_iterations,
                 rel_tol=1e-4, max_work=opts.plane_prior_work)
    # probes: fewer trajectory observations per knot span (the search needs the valley, not every frame)
    probe_obs = opts.plane_prior_probe_obs_per_span
    bo_probe = replace(bo, max_obs_per_span=probe_obs) if probe_obs and (not bo.max_obs_per_span or
                                                                         probe_obs < bo.max_obs_per_span) else bo
    samples: dict[float, tuple[State, float, Array | None]] = {}

    def at(f: float, start: State, rel_sigma: float = 1e-5, final: bool = False) -> tuple[State, float, Array | None]:
        st, _ = family.transfer(start, cam, f, gauge[1], gauge[2])
        new, inf = optimise(problem, st, replace(bo if final else bo_probe, hold_focal=((cam, f, rel_sigma),)), gauge)
        return new, float(inf["error_after"]), planes.deviation(rel, new) if rel is not None else None

    def flat_curvature(e: float) -> float:
        # the curvature at which moving the focal by 10 % raises the cost by plane_prior_min_cost_rise of itself
        return 2 * opts.plane_prior_min_cost_rise * e / 0.1**2

    f0 = float(state.intr[cam][0])
    rec: dict = {"camera": problem.names[cam], "focal_before": f0}
    if rel is None:
        step = 2 * opts.plane_prior_step
        fs = [f0 * (1 - step), f0, f0 * (1 + step)]
        for f in fs:
            samples[f] = at(f, state)
        E = np.array([samples[g][1] for g in fs])
        rise, n_diverged = probe_cost_rise(np.log(np.array(fs) / f0), E, sigma, centre_is_minimum=not use_d)
        rec |= {"applied": False, "reason": why, "cost_rise_rel": rise, "probe_step_rel": step,
                "probe_costs": E.tolist(), "probes_diverged": n_diverged,
                "focal_observable": bool(rise >= opts.plane_prior_min_cost_rise) if np.isfinite(rise) else None,
                "seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0}
        return state, rec
    dev0 = planes.deviation(rel, state)
    centre, start, step = f0, state, opts.plane_prior_step
    x, sig, fit, rounds, early = 0.0, float("inf"), {}, 0, False
    for rounds in range(1, opts.plane_prior_max_iter + 1):
        for f in (centre * (1 - step), centre, centre * (1 + step)):
            if not any(abs(np.log(f / g)) < 1e-6 for g in samples):
                samples[f] = at(f, start)
        fs = sorted(samples, key=lambda g: abs(np.log(g / centre)))[:3]
        d = np.log(np.array(fs) / centre)
        E = [samples[g][1] for g in fs]
        x, sig, fit = planes.combine(d, E, np.array([samples[g][2] for g in fs]), sigma, flat_curvature(min(E)))
        if not np.isfinite(x):
            break
        if abs(np.log(centre / f0) + x) > opts.plane_prior_stop_change:
            # the minimiser predicted from these probes lies far beyond the search range: no further
            # probes (they only walk there 30 % at a time to the same verdict)
            centre, early = centre * np.exp(x), True
            break
        x = float(np.clip(x, -0.3, 0.3))
        if abs(np.log(centre / f0) + x) > opts.plane_prior_max_change:
            centre = centre * np.exp(x)
            break
        nearest = min(samples, key=lambda g: abs(np.log(g / (centre * np.exp(x)))))
        centre, start = centre * np.exp(x), samples[nearest][0]
        if abs(x) < 0.005:
            break
        step = float(np.clip(abs(x) / 2, 0.02, 0.1))
    fs = sorted(samples)
    E = np.array([samples[g][1] for g in fs])
    rec |= {"cost_rise_rel": 0.5 * fit.get("cost_curvature", np.nan) * 0.1**2 / max(E.min(), 1e-12),
            "probes": [{"focal": g, "cost": samples[g][1], "deviation_deg": np.degrees(samples[g][2]).tolist()} for g in fs],
            **rel.summary()}
    if not np.isfinite(x):
        return state, rec | {"applied": False, "reason": "the focal search found no minimum",
                             "seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0}
    if early or abs(np.log(centre / f0)) > opts.plane_prior_max_change:
        return state, rec | {"applied": False, "met": False, "focal_searched": centre,
                             "stopped_early": early,
                             "reason": (f"the relation has no root within {opts.plane_prior_max_change:.0%} of the focal "
                                        f"(search {'predicted' if early else 'reached'} {centre / f0 - 1:+.0%}; deviation "
                                        f"{np.degrees(np.abs(dev0).max()):.1f} deg at the start)"),
                             "seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0}
    new, _, dev = at(centre, start, float(np.clip(sig, 0.005, opts.f_prior_rel)), final=True)
    if np.degrees(np.abs(dev).max()) > opts.plane_prior_max_residual_deg:
        return state, rec | {"applied": False, "met": False, "focal_searched": centre,
                             "reason": (f"the relation cannot be met along the focal family: {np.degrees(np.abs(dev).max()):.1f} "
                                        f"deg left at focal {centre / f0 - 1:+.1%} (> {opts.plane_prior_max_residual_deg:g}; "
                                        f"{np.degrees(np.abs(dev0).max()):.1f} deg at the start)"),
                             "seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0}
    rec |= {"applied": True, "met": True, "focal_after": float(new.intr[cam][0]), "change_rel": float(new.intr[cam][0] / f0 - 1),
            "sigma_rel": sig, "rounds": rounds, "deviation_before_deg": float(np.degrees(np.abs(dev0).max())),
            "deviation_after_deg": float(np.degrees(np.abs(dev).max())), **fit,
            "seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0}
    log.info("plane prior: %s focal %.1f -> %.1f (%.1f %%, sigma %.1f %%, %s), deviation %.2f -> %.2f deg, %d probes, "
             "%.1f s", rec["camera"], f0, rec["focal_after"], 100 * rec["change_rel"], 100 * sig, fit.get("cost_role"),
             rec["deviation_before_deg"], rec["deviation_after_deg"], len(samples), rec["seconds"])
    return new, rec


def fit_score(problem: Problem, state: State) -> float:
    """Median reprojection error (px) over every static and trajectory observation of the
    registered cameras, outliers included (comparable between two reconstructions of the
    same problem); inf if none."""
    es, ed = residuals(problem, state)
    e = np.concatenate([es, ed])
    e = e[~np.isnan(e)]  # behind a camera (inf) counts as a bad fit
    return float(np.median(e)) if len(e) else float("inf")


def reconstruct(problem: Problem, opts: ReconOptions) -> Result:
    """Run the incremental reconstruction for one setting; raises InitError if it cannot start.

    When two distinct initial relative poses explain the initial pair equally well
    (geometry.choose_relative_pose), the reconstruction is grown from both and the one with
    the clearly smaller fit_score is kept; if they stay within ambiguity_fit_margin of each
    other, info["ambiguous"] says so."""
    t0 = time.perf_counter()
    opts.flags  # validates the setting
    tracks = Tracks2D(problem, opts.interp_max_gap_s)
    state, gauge, info = initialise(problem, tracks, opts)
    rival_pose = info.pop("_rival_pose", None)
    rival_state = None
    if rival_pose is not None:
        a, b = (problem.names.index(n) for n in info["initial_pair"])
        rival_state = State(poses={a: Pose(), b: rival_pose}, intr={k: v.copy() for k, v in state.intr.items()},
                            sync=dict(state.sync), static_inlier=state.static_inlier.copy(),
                            dynamic_inlier=state.dynamic_inlier.copy())
    state, ba_infos, order, dropped = _grow(problem, state, tracks, opts, gauge, info)
    if rival_state is not None:
        try:
            rival_state, rival_infos, rival_order, rival_dropped = _grow(problem, rival_state, tracks, opts, gauge, info)
        except InitError:
            rival_state = None
    if rival_state is not None:
        mine, theirs = fit_score(problem, state), fit_score(problem, rival_state)
        info["ambiguity_fit_scores_px"] = [mine, theirs]
        if theirs < (1 - opts.ambiguity_fit_margin) * mine:
            state, ba_infos, order, dropped = rival_state, rival_infos, rival_order, rival_dropped
            info["ambiguity_resolved"] = f"the rival initial pose fits better after BA ({theirs:.3g} vs {mine:.3g} px)"
            info.pop("ambiguous")
        elif mine < (1 - opts.ambiguity_fit_margin) * theirs:
            info["ambiguity_resolved"] = f"the chosen initial pose fits better after BA ({mine:.3g} vs {theirs:.3g} px)"
            info.pop("ambiguous")
        else:
            info["ambiguous"] += f"; after BA both fit within {opts.ambiguity_fit_margin:.0%} ({mine:.3g} / {theirs:.3g} px)"
    use_s, use_d, _ = opts.flags
    if opts.plane_prior:
        try:
            state, info["plane_prior"] = plane_prior(problem, state, opts, gauge)
        except (RuntimeError, np.linalg.LinAlgError, ValueError) as exc:  # a probe BA failed: keep the reconstruction
            log.warning("plane prior skipped: %s", exc)
            info["plane_prior"] = {"applied": False, "reason": f"probe failed: {type(exc).__name__}: {exc}"[:300]}
    thr = opts.outlier_px * 2
    covariances = marginal_covariances(state)
    c_sig = time.process_time()
    sig = relative_pose_sigmas(state, gauge[0])
    info["pose_sigmas"] = sig if "indeterminant" in sig else {problem.names[c]: v for c, v in sig.items()}
    info["pose_sigmas_cpu_seconds"] = time.process_time() - c_sig
    if not use_d:
        # static-only: trajectories triangulated and refined with the cameras held fixed
        state.dynamic_inlier = np.ones(len(problem.dynamic), bool)
        samples = triangulate_trajectories(problem, state, tracks, opts, thr)
        state.splines, state.spline_object = fit_trajectory_splines(samples, opts, scene_scale(state))
        if state.splines:
            bo = opts.ba(use_static=False, use_dynamic=True, optimise_sync=False, fix_cameras=True,
                         motion_sigma=opts.motion_sigma_rel * scene_scale(state))
            state, _ = optimise(problem, state, bo, gauge)
            state, _ = reject_outliers(problem, state, opts.outlier_px, bo)
            dropped = reject_inconsistent_objects(problem, state, opts)
    state.covariances = covariances
    info.update({"objects_dropped": dropped, "registration_order": order, "registered": [problem.names[c] for c in sorted(state.poses)],
                 "ba": ba_infos, "seconds": time.perf_counter() - t0, "static_points": len(state.points),
                 "splines": len(state.splines)})
    return Result(state, info)
