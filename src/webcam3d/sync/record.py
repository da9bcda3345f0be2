"""The refined best peak of a pair as its sync record: refinement at the peak, association
rounds on the associated track pairs, the rate held at nominal when it does not differ
significantly, the record's mapping and uncertainties, and its final status (an ambiguous
pair's refined peak becomes its `candidate`)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, replace

import numpy as np

from webcam3d.sync.associate import _associate, pair_median_max, reported_pairs, track_pairs
from webcam3d.sync.conf import SyncConf
from webcam3d.sync.refinement import refine
from webcam3d.sync.samples import Samples, Segment

log = logging.getLogger(__name__)
Array = np.ndarray
RATE0 = 1.0  # the nominal rate: tau_b = tau_a + offset when both cameras run at their nominal fps


@dataclass(frozen=True)
class _Pair:
    """What the search and the refinement of one pair share: all samples of a and the fine
    search's subset, b's segments, the settings, the nominal frame rates, the camera names, the
    static F and homography as given (or None) and the start time of sync_pair."""

    sa: Samples
    sa_f: Samples
    segs_b: list[Segment]
    conf: SyncConf
    fps_a: float
    fps_b: float
    names: tuple[str, str]
    F: Array | None
    H_static: Array | None
    t_start: float


def _failed(reason: str, base: dict) -> dict:
    log.warning("sync %s__%s failed: %s", base.get("camera_a"), base.get("camera_b"), reason)
    return base | {"status": "failed", "reason": reason}


CANDIDATE_KEYS = ("status", "reason", "a", "b", "sigma_a", "sigma_b", "rate", "offset_s", "tau_mid_a", "sigma_rate",
                  "sigma_offset_s", "alpha_a", "beta_a", "alpha_b", "beta_b", "sigma_beta_b_s", "peak_ratio",
                  "peak_score", "second_peak_score", "model", "n_inliers", "residual_px", "rate_held_nominal",
                  "track_pairs")


def _with_candidate(ambiguous: dict | None, rec: dict) -> dict:
    """An ambiguous pair (ambiguous: its failed record) keeps that record unchanged and gains
    `candidate`: its refined best peak (rec; status "unreliable", or "failed" when the refinement
    failed), for the multi-camera solve to accept only when it closes cycles (solve_cameras).
    Without ambiguity rec itself."""
    if ambiguous is None:
        return rec
    cand = {k: rec[k] for k in CANDIDATE_KEYS if k in rec}
    if rec["status"] == "unreliable":
        log.info("sync %s__%s: candidate frame_b = %.6f frame_a + %.3f (peak ratio %.2f), for the cycle check",
                 rec["camera_a"], rec["camera_b"], rec["a"], rec["b"], rec["peak_ratio"])
    return ambiguous | {"candidate": cand}


def refine_best(job: _Pair, srch: dict, key: str, ambiguous: dict | None, base: dict, tried: str) -> dict:
    """Refine the best peak of the search srch (of model key) into the record (the ambiguous
    pair's candidate when ambiguous, its failed record, is given). base: the record so far, which
    gains association_rounds, rate_free_fit and rate_held_nominal; tried: the models tried, for a
    failure reason."""
    kind = "F" if key == "static" else key
    static = key == "static"
    offset0, M0 = srch["offset_s"], srch["M"]
    if M0 is None:
        return _with_candidate(ambiguous, _failed("no model could be estimated at the best offset", base))
    Hs = np.asarray(job.H_static, float) if kind == "P" else None
    ref, pairs, rounds = _refine_associated(job, offset0, np.asarray(M0, float), static, kind, Hs)
    base["association_rounds"] = rounds
    sigma_assoc = ref["sigma_px"]
    ref, rate_free, held = _hold_rate(job, ref, pairs, static, kind, Hs)
    base["rate_free_fit"] = rate_free
    base["rate_held_nominal"] = bool(held)
    out = _pair_record(job, base, ref, pairs, sigma_assoc, kind, Hs)
    out["time_s"] = time.perf_counter() - job.t_start
    return _final(job, out, ref, pairs, ambiguous, tried)


def _refine_associated(job: _Pair, offset0: float, M0: Array, static: bool, kind: str,
                       Hs: Array | None) -> tuple[dict, list[dict], int]:
    """refine at the peak, then further passes restricted to the associated track pairs (no
    cross-object outliers), until the associated pairs no longer change (the estimate and the
    association agree): (refinement, track pairs, passes)."""
    sa, segs_b, conf = job.sa, job.segs_b, job.conf
    ref = refine(sa, segs_b, RATE0, offset0, M0, conf, fix_model=static, kind=kind, H=Hs)
    pairs = track_pairs(sa, segs_b, ref["i"], ref["k"], ref["d"], conf, ref["sigma_px"])
    rounds = 0
    while pairs and rounds < conf.refine_rounds:
        rounds += 1
        allowed = {(p["track_a"], p["track_b"]) for p in pairs}
        ref = refine(sa, segs_b, ref["rate"], ref["offset"], ref["model"], conf, static, kind, allowed, H=Hs)
        mk, mm = ("F", ref["F"]) if kind == "P" else (kind, ref["model"])
        i_all, k_all, _, d_all = _associate(sa, segs_b, ref["rate"], ref["offset"], mm, mk)
        pairs = track_pairs(sa, segs_b, i_all, k_all, d_all, conf, ref["sigma_px"])
        if {(p["track_a"], p["track_b"]) for p in pairs} == allowed:
            break
    return ref, pairs, rounds


def _hold_rate(job: _Pair, ref: dict, pairs: list[dict], static: bool, kind: str,
               Hs: Array | None) -> tuple[dict, dict, bool]:
    """A rate that does not differ significantly from the nominal fps ratio is held at it: its
    noise (tracking errors) would otherwise tilt the mapping, which is extrapolated from the
    middle of the overlap to frame 0 and to the ends. (refinement, the free fit's rate and
    sigma_rate, whether the rate is held)."""
    sa, segs_b, conf = job.sa, job.segs_b, job.conf
    rate_free = dict(rate=ref["rate"], sigma_rate=float(np.sqrt(ref["cov"][0, 0])) if np.isfinite(ref["cov"][0, 0]) else None)
    held = (conf.refine_rate and conf.rate_hold_z > 0 and rate_free["sigma_rate"] is not None
            and abs(ref["rate"] - RATE0) < conf.rate_hold_z * rate_free["sigma_rate"])
    if held:
        allowed = {(p["track_a"], p["track_b"]) for p in pairs} or None
        ref_h = refine(sa, segs_b, RATE0, ref["offset"] + (ref["rate"] - RATE0) * float(np.median(sa.t[ref["i"]])),
                       ref["model"], replace(conf, refine_rate=False), static, kind, allowed, H=Hs)
        if ref_h["n_inliers"] >= conf.min_support:
            cov_h = ref_h["cov"].copy()
            cov_h[0, 0] = rate_free["sigma_rate"] ** 2  # the rate's uncertainty stays that of the free fit
            ref = ref_h | {"cov": cov_h}
        else:
            held = False
    return ref, rate_free, held


def _pair_record(job: _Pair, base: dict, ref: dict, pairs: list[dict], sigma_assoc: float, kind: str,
                 Hs: Array | None) -> dict:
    """base with the refined mapping (frame_b = a frame_a + b; alpha, beta with camera a as
    reference), its uncertainties, the model and the reported track pairs (status "ok")."""
    fps_a, fps_b, conf, sa = job.fps_a, job.fps_b, job.conf, job.sa
    rate, offset = ref["rate"], ref["offset"]
    a = rate * fps_b / fps_a
    b = offset * fps_b
    cov = ref["cov"]
    sd_rate, sd_off = (float(np.sqrt(cov[0, 0])), float(np.sqrt(cov[1, 1]))) if np.all(np.isfinite(cov)) else (np.nan, np.nan)
    alpha_b = 1.0 / (a * fps_a)
    dims = 2 if kind == "H" else 1  # transfer (H) or Sampson residuals: the pairs' median bound
    return base | dict(
        status="ok",
        reason="",
        a=a,
        b=b,
        sigma_a=sd_rate * fps_b / fps_a,
        sigma_b=sd_off * fps_b,
        rate=rate,
        offset_s=offset,
        tau_mid_a=float(np.median(sa.t[ref["i"]])) if len(ref["i"]) else 0.0,
        sigma_rate=sd_rate,
        sigma_offset_s=sd_off,
        alpha_a=1.0 / fps_a,
        beta_a=0.0,
        alpha_b=alpha_b,
        beta_b=-b * alpha_b,
        sigma_beta_b_s=sd_off / rate,
        F=ref["F"] if kind in ("F", "P") else None,
        H=ref["model"] if kind == "H" else None,
        H_static=Hs,
        epipole_b=ref["model"] if kind == "P" else None,
        n_inliers=ref["n_inliers"],
        n_associated_samples=int(len(ref["d"])),
        residual_px=ref["sigma_px"],
        track_pairs=reported_pairs(pairs, conf, sigma_assoc, dims),
        n_track_pairs_refined=len(pairs),
        pair_median_max_px=pair_median_max(conf, sigma_assoc, dims),
    )


def _final(job: _Pair, out: dict, ref: dict, pairs: list[dict], ambiguous: dict | None, tried: str) -> dict:
    """The record's status: failed when the refinement kept too few inliers or moved the rate too
    far, "unreliable" as the candidate of an ambiguous pair, else out ("ok")."""
    conf, names, rate = job.conf, job.names, out["rate"]
    if ref["n_inliers"] < conf.min_support:
        return _with_candidate(ambiguous, _failed(f"refinement kept only {ref['n_inliers']} inliers", out))
    if abs(rate - 1.0) > conf.max_rate_change:
        return _with_candidate(ambiguous, _failed(
            f"refinement moved the frame-rate ratio by {100 * (rate - 1):+.2f} % from the nominal fps "
            f"(more than {100 * conf.max_rate_change:.1f} %): not trusted" + tried, out))
    if ambiguous is not None:
        return _with_candidate(ambiguous, out | {"status": "unreliable", "reason": ambiguous["reason"]})
    log.info(
        "sync %s__%s: frame_b = %.6f frame_a + %.3f (+-%.3f frames), %d inliers, %d track pairs, %.1f s",
        names[0], names[1], out["a"], out["b"], out["sigma_b"], ref["n_inliers"], len(pairs), out["time_s"],
    )
    return out
