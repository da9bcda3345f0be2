"""Synchronisation of one camera pair (sync_pair): the offset searches of the static F, the
plane + parallax model and the trajectory models, the choice among them, the peak checks and the
refinement of the best peak into the pair's sync record."""

from __future__ import annotations

import logging
import time
from dataclasses import asdict
from typing import Callable

import cv2
import numpy as np
import pandas as pd

from webcam3d.sync.conf import SyncConf
from webcam3d.sync.motion import _motion_note
from webcam3d.sync.record import RATE0, _failed, _Pair, _with_candidate, refine_best
from webcam3d.sync.samples import Samples, Segment, fit_segments, sample_segments, subsample
from webcam3d.sync.scoring import score_offsets
from webcam3d.sync.search import _search

log = logging.getLogger(__name__)
Array = np.ndarray


def model_order(conf: SyncConf) -> list[str]:
    """The trajectory models of conf.models in search order: the most constrained first (H, planar
    motion: point to point, then F: point to line). Planar motion satisfies every F = [e]_x H and a
    free F also fits chance pairings, so once H has a good (distinct) peak, F cannot have a more
    distinct one and is not searched (conf.stop_at_good_model)."""
    rank = {"H": 0, "F": 1}
    return sorted(conf.models, key=lambda m: rank.get(m, 2))


def sync_pair(
    tracks_a: pd.DataFrame,
    tracks_b: pd.DataFrame,
    fps_a: float,
    fps_b: float,
    conf: SyncConf = SyncConf(),
    F: Array | None = None,
    undistort_a: Callable[[Array], Array] | None = None,
    undistort_b: Callable[[Array], Array] | None = None,
    names: tuple[str, str] = ("a", "b"),
    H_static: Array | None = None,
) -> dict:
    """Synchronise camera b to camera a from their 2D tracks (schemas.TRACKS tables).

    fps_*: nominal frame rates; F: static fundamental matrix (x_b^T F x_a = 0 on the track
    pixels, after undistort_* when given) or None to estimate it from the trajectories.
    H_static: homography x_b ~ H x_a of the static scene (planar or distant, same pixels) or
    None; when given (and conf.parallax) and no static F is good, the plane + parallax model
    F = [e_b]_x H_static (only the epipole free) is searched before the free trajectory models.
    Returns the sync record (see the package docstring; keys a, b, alpha_*, beta_*, sigma_*,
    track_pairs, score_curve, status, reason; `candidate` for an ambiguous pair). Deterministic
    for a given conf.seed. An ambiguous pair whose candidate refinement breaks down numerically
    (a wrong peak can diverge) keeps its failed record, with a failed candidate that says why.
    """
    t_start = time.perf_counter()
    rng = np.random.default_rng(conf.seed)
    base = _base_record(names, fps_a, fps_b, F, H_static, conf)
    segs_a = fit_segments(tracks_a, fps_a, conf, undistort_a)
    segs_b = fit_segments(tracks_b, fps_b, conf, undistort_b)
    base |= dict(n_segments_a=len(segs_a), n_segments_b=len(segs_b), track_s_a=sum(s.t1 - s.t0 for s in segs_a),
                 track_s_b=sum(s.t1 - s.t0 for s in segs_b))
    if not segs_a or not segs_b:
        which = names[0] if not segs_a else names[1]
        return _failed(f"no usable track (>= {conf.min_track_s} s) in camera {which}", base)
    sa = sample_segments(segs_a, conf.sample_hz)
    offs = _offset_grid(segs_a, segs_b, conf)
    if offs is None:
        return _failed("no overlapping motion: the tracks cannot overlap in time within the search range", base)
    job = _Pair(sa, subsample(sa, conf.fine_max_samples), segs_b, conf, fps_a, fps_b, names, F, H_static, t_start)
    searches = _run_searches(job, subsample(sa, conf.coarse_max_samples), offs, rng, base)
    key = _best_key(searches, conf)
    _describe(base, searches, key, offs)
    done, ambiguous, tried = _check_peak(job, searches, key, base)
    if done is not None:
        return done
    if ambiguous is None:
        return refine_best(job, searches[key], key, None, base, tried)
    try:
        return refine_best(job, searches[key], key, ambiguous, base, tried)
    except (np.linalg.LinAlgError, ValueError, cv2.error) as exc:
        why = f"candidate refinement failed: {type(exc).__name__}: {exc}"
        log.info("sync %s__%s: %s", names[0], names[1], why)
        return _with_candidate(ambiguous, {"status": "failed", "reason": why})


def _base_record(names: tuple[str, str], fps_a: float, fps_b: float, F: Array | None, H_static: Array | None,
                 conf: SyncConf) -> dict:
    """The keys every sync record starts with (cameras, frame rates, convention, sources, conf)."""
    return dict(
        camera_a=names[0],
        camera_b=names[1],
        fps_a=float(fps_a),
        fps_b=float(fps_b),
        convention=(
            "pair mapping frame_b = a * frame_a + b; with camera a as reference "
            "t = alpha * frame + beta (alpha_a = 1/fps_a, beta_a = 0)"
        ),
        F_source="static" if F is not None else "trajectories",
        static_F_given=F is not None,
        static_H_given=H_static is not None,
        conf=asdict(conf),
        track_pairs=[],
        score_curve={"offset_s": [], "score": []},
    )


def _offset_grid(segs_a: list[Segment], segs_b: list[Segment], conf: SyncConf) -> Array | None:
    """The coarse grid of offsets (s), restricted to those for which any track overlaps at all;
    None when none does within the search range."""
    lo = max(-conf.search_range_s, min(s.t0 for s in segs_b) - max(s.t1 for s in segs_a))
    hi = min(conf.search_range_s, max(s.t1 for s in segs_b) - min(s.t0 for s in segs_a))
    if hi <= lo:
        return None
    return np.arange(np.floor(lo / conf.coarse_step_s), np.ceil(hi / conf.coarse_step_s) + 1) * conf.coarse_step_s


def _need(conf: SyncConf, key: str) -> float:
    """Peak ratio a search of model key needs. A free trajectory model fits chance pairings too,
    and the plane + parallax epipole is fitted to the trajectories too: both need a clearer peak
    than a static F."""
    return conf.min_peak_ratio if key == "static" else conf.min_peak_ratio_trajectory


def _good(conf: SyncConf, sv: dict, key: str) -> bool:
    """A search with a distinct (peak ratio), supported peak that is not a flat hill."""
    return (sv["peak_ratio"] >= _need(conf, key) and sv["peak_score"] >= conf.min_support
            and not sv.get("hill_width_s", 0.0) > conf.max_hill_s)


def _run_searches(job: _Pair, sa_c: Samples, offs: Array, rng: np.random.Generator, base: dict) -> dict:
    """The searches by model key: the static F when given (vetted, _vet_static), else or when it
    is not good the plane + parallax model when a static homography is given, else or when that
    is not good the trajectory models in model_order (up to the first good one with
    conf.stop_at_good_model). sa_c: the coarse grid's samples of a."""
    conf, F, H_static, sa_f, segs_b = job.conf, job.F, job.H_static, job.sa_f, job.segs_b
    searches = {}
    vet_failed = False
    if F is not None:
        searches["static"] = _search(sa_c, sa_f, segs_b, offs, RATE0, conf, F, rng, "F")
        if conf.check_static and _good(conf, searches["static"], "static"):
            vet_failed = _vet_static(job, searches["static"], rng, base)
    static_good = F is not None and not vet_failed and _good(conf, searches["static"], "static")
    if H_static is not None and conf.parallax and not static_good:
        searches["P"] = _search(subsample(job.sa, conf.parallax_coarse_samples), sa_f, segs_b, offs, RATE0, conf, None,
                                rng, "P", np.asarray(H_static, float))
    if not static_good and not ("P" in searches and _good(conf, searches["P"], "P")):
        for kk in model_order(conf):
            searches[kk] = _search(sa_c, sa_f, segs_b, offs, RATE0, conf, None, rng, kk)
            if conf.stop_at_good_model and _good(conf, searches[kk], kk):
                break
    return searches


def _vet_static(job: _Pair, sv: dict, rng: np.random.Generator, base: dict) -> bool:
    """Vet a good static F where it peaks: the trajectories' own models, fitted at the same
    offsets, must not explain far more (else the static F is wrong and all models run). Records
    base["static_vet"]; True when the static F fails."""
    conf = job.conf
    o0 = sv["offset_s"]
    win = o0 + np.arange(-2, 3) * conf.fine_step_s
    local = {kk: float(score_offsets(job.sa_f, job.segs_b, win, RATE0, conf.inlier_px, conf, None, rng, kk)[0].max())
             for kk in conf.models}
    base["static_vet"] = {"offset_s": o0, "static_score": sv["peak_score"], "trajectory": local}
    return sv["peak_score"] < conf.static_min_share * max(local.values(), default=0.0)


def _best_key(searches: dict, conf: SyncConf) -> str:
    """The search that wins: a good static F unless the trajectories' own model explains far more
    (then the static F is wrong), then a good plane + parallax model, then the good trajectory
    model with the most distinct peak (planar motion: H; 3D motion: F)."""
    traj_models = [k for k in searches if k not in ("static", "P")]
    traj_best = max([searches[k]["peak_score"] for k in traj_models if _good(conf, searches[k], k)], default=0.0)
    static_ok = "static" in searches and _good(conf, searches["static"], "static") and (
        searches["static"]["peak_score"] >= conf.static_min_share * traj_best
    )
    return max(searches, key=lambda kk: (kk == "static" and static_ok, kk == "P" and _good(conf, searches[kk], kk),
                                         _good(conf, searches[kk], kk) and kk != "static",
                                         searches[kk]["peak_score"] * min(searches[kk]["peak_ratio"], 3.0)))


def _describe(base: dict, searches: dict, key: str, offs: Array) -> None:
    """Record the chosen model (key), its score curve and peaks, and every search, in base."""
    srch = searches[key]
    kind = "F" if key == "static" else key
    base["F_source"] = "static" if key == "static" else ("static homography + trajectory epipole" if kind == "P"
                                                         else "trajectories")
    base["score_curve"] = {"offset_s": offs, "score": srch["coarse"]}
    base["model"] = kind
    base["searches"] = {kk: {x: v for x, v in sv.items() if x not in ("coarse", "M")} for kk, sv in searches.items()}
    base |= {x: srch[x] for x in ("peak_score", "second_peak_score", "peak_ratio", "coarse_peaks_s")}


def _check_peak(job: _Pair, searches: dict, key: str, base: dict) -> tuple[dict | None, dict | None, str]:
    """The checks of the chosen search's best peak: (the failed record when the pair stops here or
    None, the failed record of an ambiguous pair whose best peak is still refined as a candidate
    or None, the models tried for a failure reason)."""
    conf, srch = job.conf, searches[key]
    kind = "F" if key == "static" else key
    if srch["peak_score"] <= 0:
        return _failed("no overlapping motion: no epipolar-consistent trajectory correspondences at any offset",
                       base), None, ""
    best, second, ratio = srch["peak_score"], srch["second_peak_score"], srch["peak_ratio"]
    tried = "; models tried: " + ", ".join(
        f"{kk} peak {sv['offset_s']:.2f} s ratio {sv['peak_ratio']:.2f}"
        + (f" hill {sv['hill_width_s']:.1f} s" if np.isfinite(sv.get("hill_width_s", np.nan)) else "")
        for kk, sv in searches.items())
    if best < conf.min_support:
        return _failed(
            f"too little trajectory support: {best:.0f} distinct inlier cells < {conf.min_support} "
            "(single short track or no common motion)",
            base,
        ), None, tried
    flat = srch.get("hill_width_s", 0.0) > conf.max_hill_s
    if flat or ratio < _need(conf, key):
        motion = _motion_note(searches, job.sa_f, job.segs_b, RATE0, job.F, job.H_static, conf,
                              max(job.fps_a, job.fps_b))
        base["epipolar_motion"] = motion[0]
    if flat:
        return _failed(
            f"flat score curve ({kind}): the support stays >= {conf.peak_hill_share:.0%} of the best over "
            f"{srch['hill_width_s']:.1f} s (> {conf.max_hill_s} s): too little motion to fix the offset"
            + motion[1] + tried,
            base,
        ), None, tried
    if ratio < _need(conf, key):
        ambiguous = _failed(
            f"ambiguous offset ({kind}{' from the trajectories alone' if key in ('F', 'H') else ''}): best peak "
            f"{best:.0f} at {srch['offset_s']:.2f} s vs {second:.0f} at "
            f"{srch['second_offset_s']:.2f} s (ratio {ratio:.2f} < {_need(conf, key)})" + motion[1] + tried,
            base,
        )
        return (None if conf.candidates else ambiguous), ambiguous, tried
    return None, None, tried
