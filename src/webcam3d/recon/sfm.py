"""Incremental reconstruction: initial pair, essential matrix, triangulation, spline fits,
PnP registration of further cameras, repeated bundle adjustment with outlier rejection, the
ground-plane prior (webcam3d.recon.focal_search) and the marginal 1-sigmas of the poses."""

from __future__ import annotations

import logging
import time
from dataclasses import replace

import numpy as np

from webcam3d.camera import Pose
from webcam3d.recon import geometry as geo
from webcam3d.recon.ba import optimise, reject_outliers, residuals
from webcam3d.recon.focal_search import plane_prior
from webcam3d.recon.marginals import marginal_covariances, relative_pose_sigmas
from webcam3d.recon.options import InitError, ReconOptions, Result
from webcam3d.recon.problem import Problem, State
from webcam3d.recon.structure import fit_trajectory_splines, scene_scale, triangulate_static, triangulate_trajectories
from webcam3d.recon.tracks import Tracks2D, dynamic_pair_correspondences, static_pair_correspondences

log = logging.getLogger(__name__)
Array = np.ndarray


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
