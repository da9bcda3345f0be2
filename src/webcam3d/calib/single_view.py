"""Single-view self-calibration from straight scene lines (after Lochman et al. 2021, in spirit):
LSD line segments chained into circular arcs (calib.arcs) -> division parameter that straightens them
(calib.arc_distortion) -> vanishing points -> focal length from orthogonal vanishing directions
(calib.vanishing; principal point at the image centre).

Coordinates (webcam3d.calib.coords): distortion centre c = image centre, scale
s = max(w, h) / 2, q = (p - c) / s, undistorted (q, 1 + lam |q|^2).
SIMPLE_DIVISION k = lam * (f / s)^2, k_pix = lam / s^2.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict

import cv2
import numpy as np

from webcam3d import geometry
from webcam3d.calib.arc_distortion import estimate_division, merge_collinear, pack
from webcam3d.calib.arcs import detect_arcs
from webcam3d.calib.coords import centre_scale, corner_r2, lam_lower_bound
from webcam3d.calib.options import SingleViewConf
from webcam3d.calib.vanishing import (
    choose_manhattan,
    detect_vanishing_points,
    focal_from_vps,
    focal_pp_sensitivity_vp,
    focal_std_vps,
    line_segments,
    refine_distortion,
    triplet_focal_spread,
    triplet_inconsistency,
)

Array = np.ndarray
log = logging.getLogger(__name__)

__all__ = ["SingleViewConf", "calibrate_single_view", "single_view_with_arcs", "calibrate_from_arcs", "undistort_image"]


def calibrate_from_arcs(arcs: list[Array], width: int, height: int, conf: SingleViewConf = SingleViewConf()) -> dict:
    """Division parameter, vanishing points and focal length from arcs [M_i x 2] (distorted px)."""
    t0 = time.perf_counter()
    c, s = centre_scale(width, height)
    rec: dict = {"width": width, "height": height, "cx": c[0], "cy": c[1], "scale": s, "f": np.nan,
                 "k": np.nan, "k_pix": np.nan, "lam": np.nan, "lam_std": np.nan, "params": None,
                 "n_arcs": len(arcs), "n_arcs_straight": 0, "n_arcs_informative": 0, "n_lines": 0,
                 "n_vps": 0, "vps": [], "manhattan": None, "f_std": np.nan, "confidence": 0.0,
                 "conf": asdict(conf)}
    if len(arcs) < conf.min_arcs:
        return _done(rec, t0, "failed", f"too few line arcs ({len(arcs)} < {conf.min_arcs}): no usable line structure")
    arcs_q, weights, d = _distortion(arcs, width, height, conf)
    rec["n_arcs_merged"] = len(arcs_q)
    lam, inl = d["lam"], d["inliers"]
    rec.update(lam=lam, lam_std=d["lam_std"], k_pix=lam / s**2, n_arcs_straight=int(inl.sum()),
               n_arcs_informative=int(d["informative"].sum()))
    if inl.sum() < conf.min_arcs:
        return _done(rec, t0, "failed", f"only {int(inl.sum())} arcs are straight under one distortion: no usable line structure")
    lam, lines, mids, lens, vps = _joint(arcs_q, weights, inl, lam, rec, conf)
    rec["n_vps"] = len(vps)
    rec["vps"] = [{"v": vp["v"], "n_lines": len(vp["lines"]), "support": vp["support"]} for vp in vps]
    m = choose_manhattan(vps, conf)
    if m is None:
        return _done(rec, t0, "failed", f"no usable Manhattan structure: {len(vps)} vanishing points, no orthogonal pair "
                     "with a plausible focal length (distortion estimate kept)")
    status, reason = _focal(rec, vps, m, lens, conf)
    return _done(rec, t0, status, reason)


def _joint(arcs_q: list[Array], weights: Array, inl: Array, lam: float, rec: dict, conf: SingleViewConf) -> tuple:
    """Vanishing points of the straight arcs, then lam refined by their straightness and
    convergence together (refine_distortion) and the vanishing points found again with it.
    Records lam_lines (straightness alone) and lam. Returns (lam, lines, mids, lens, vps)."""
    A = pack(arcs_q, weights)
    lines, mids, lens = line_segments(A, lam, inl)
    vps = detect_vanishing_points(lines, mids, lens, conf)
    rec["lam_lines"] = lam
    if len(vps) >= 2 and conf.vp_lam_window > 0:
        sel = np.flatnonzero(inl)
        lo = lam_lower_bound(conf.lam_min, corner_r2(rec["width"], rec["height"]))
        lam = refine_distortion(pack([arcs_q[i] for i in sel], weights[sel]), [np.asarray(vp["lines"]) for vp in vps], lam,
                                conf.vp_lam_window, (lo, conf.lam_max))
        lines, mids, lens = line_segments(A, lam, inl)
        vps = detect_vanishing_points(lines, mids, lens, conf)
    rec.update(lam=lam, k_pix=lam / rec["scale"] ** 2)
    return lam, lines, mids, lens, vps


def _done(rec: dict, t0: float, status: str, reason: str) -> dict:
    rec["status"], rec["reason"], rec["seconds"] = status, reason, time.perf_counter() - t0
    log.info("single-view calibration: %s (%s) in %.2f s", status, reason, rec["seconds"])
    return rec


def _distortion(arcs: list[Array], width: int, height: int, conf: SingleViewConf) -> tuple[list[Array], Array, dict]:
    """lam from the arcs, twice re-estimated after joining collinear pieces (longer arcs).
    Returns (arcs in scaled coordinates, their weights, estimate_division's result)."""
    c, s = centre_scale(width, height)
    arcs_q = [(np.asarray(a, float) - c) / s for a in arcs]
    weights = np.array([len(a) for a in arcs], float)
    r2max = corner_r2(width, height)
    d = estimate_division(arcs_q, weights, s, conf, r2max)
    for _ in range(2):
        arcs_q = merge_collinear(arcs_q, d["lam"], conf.line_rms_px / s)
        weights = np.array([len(a) for a in arcs_q], float)
        d = estimate_division(arcs_q, weights, s, conf, r2max)
    return arcs_q, weights, d


def _triplet_check(vps: list[dict], m: dict, s: float, conf: SingleViewConf) -> tuple[float, float, str]:
    """Spread and inconsistency (sigma) of the pairwise focals of an orthogonal triplet (NaN
    without a third VP), and the problem when they disagree beyond max_triplet_sigma ('' if not).
    Disagreement means a VP is wrong or the principal point is off (which one is not known)."""
    spread = triplet_focal_spread(vps, m["pair"], m["third"]) if m["third"] is not None else float("nan")
    incons = triplet_inconsistency(vps, m["pair"], m["third"]) if m["third"] is not None else float("nan")
    if not (np.isfinite(incons) and incons > conf.max_triplet_sigma):
        return spread, incons, ""
    i, j, k3 = m["pair"][0], m["pair"][1], m["third"]
    fs = [focal_from_vps(vps[a]["v"], vps[b]["v"]) * s for a, b in ((i, j), (i, k3), (j, k3))]
    return spread, incons, (f"orthogonal triplet inconsistent: its pairwise focal lengths "
                            f"{', '.join('-' if not np.isfinite(x) else f'{x:.0f}' for x in fs)} px disagree by {incons:.1f} sigma "
                            "(a vanishing point is wrong or the principal point is far from the centre)")


def _pair_rel(vps: list[dict], i: int, j: int, r_pp: float) -> tuple[float, float, float, float]:
    """Relative 1-sigma of the focal of VPs i, j (lines and a principal-point error r_pp,
    scaled units, combined), its focal (scaled units), and the two parts."""
    fij = focal_from_vps(vps[i]["v"], vps[j]["v"])
    if not np.isfinite(fij):
        return np.inf, np.nan, np.inf, np.inf
    sd = focal_std_vps(vps[i], vps[j]) / fij
    pp = focal_pp_sensitivity_vp(vps[i]["v"], vps[j]["v"], r_pp)
    return float(np.hypot(sd, pp)), fij, sd, pp


def _focal(rec: dict, vps: list[dict], m: dict, lens: Array, conf: SingleViewConf) -> tuple[str, str]:
    """Focal length of the Manhattan structure m: of a consistent triplet's three pairs the one
    with the smallest 1-sigma, which covers the VPs' line residuals and the principal point the
    focal assumes at the image centre (pp_radius_frac of the long side, worst direction).
    Fills the record's focal fields; returns (status, reason)."""
    width, height, s, lam = rec["width"], rec["height"], rec["scale"], rec["lam"]
    r_pp = conf.pp_radius_frac * max(width, height) / s
    manh = {"pair": m["pair"], "third": m["third"], "third_angle_deg": m["third_angle_deg"], "rival": m["rival"]}
    spread, incons, inconsistent = _triplet_check(vps, m, s, conf)
    pairs = [m["pair"]] if m["third"] is None else [m["pair"], (m["pair"][0], m["third"]), (m["pair"][1], m["third"])]
    best = min(pairs, key=lambda ij: _pair_rel(vps, *ij, r_pp)[0])
    rel, f_sc, rel_vp, pp_sens = _pair_rel(vps, *best, r_pp)
    if tuple(best) != tuple(m["pair"]):
        k3 = ({*m["pair"], m["third"]} - set(best)).pop()
        manh["pair"], manh["third"] = tuple(best), k3
    rec["manhattan"] = manh
    rec["focal_pp_sensitivity"], rec["triplet_focal_spread"], rec["triplet_inconsistency_sigma"] = pp_sens, spread, incons
    f = f_sc * s
    rec["f"], rec["f_std_vp"], rec["f_std"] = f, rel_vp * f, rel * f
    rec["k"] = lam * f_sc**2
    rec["params"] = [f, rec["cx"], rec["cy"], rec["k"]]
    used = [*manh["pair"]] + ([manh["third"]] if manh["third"] is not None else [])
    rec["n_lines"] = int(sum(len(vps[i]["lines"]) for i in used))
    frac = m["support"] / max(float(lens.sum()), 1e-12)
    rec["confidence"] = float(np.clip(frac * (1.0 if m["third"] is not None else 0.6) / (1 + rel / conf.max_rel_focal_std), 0, 1))
    if inconsistent:
        return "unreliable", inconsistent
    rival = m["rival"]
    if rival is not None and rival["score"] >= conf.rival_score_ratio * m["score"]:
        return "unreliable", (f"two orthogonal interpretations of the lines disagree: focal {m['f_scaled'] * s:.0f} px from vanishing "
                              f"points {m['pair'][0]}, {m['pair'][1]} or {rival['f_scaled'] * s:.0f} px from {rival['pair'][0]}, "
                              f"{rival['pair'][1]}, with {100 * rival['score'] / m['score']:.0f} % of its support")
    if rel > conf.max_rel_focal_std:
        return "unreliable", (f"focal from vanishing points unstable (relative 1-sigma {rel:.3f} > {conf.max_rel_focal_std}: "
                              f"{rel_vp:.3f} from the lines, {pp_sens:.3f} from a principal-point error of "
                              f"{100 * conf.pp_radius_frac:.0f} % of the image size)")
    kind = "orthogonal triplet" if m["third"] is not None else "orthogonal pair only"
    return "ok", f"{kind}, {rec['n_lines']} lines, {rec['n_arcs_straight']} straight lines from {rec['n_arcs']} arcs"


def calibrate_single_view(image: Array, conf: SingleViewConf = SingleViewConf()) -> dict:
    """Single-view calibration of a background image ([H x W] grey or [H x W x 3] BGR uint8)."""
    return single_view_with_arcs(image, conf)[0]


def single_view_with_arcs(image: Array, conf: SingleViewConf = SingleViewConf()) -> tuple[dict, list[Array]]:
    """`calibrate_single_view`'s record and the arcs it calibrated from ([M_i x 2] distorted px)."""
    t0 = time.perf_counter()
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    arcs = detect_arcs(gray, conf)
    rec = calibrate_from_arcs(arcs, gray.shape[1], gray.shape[0], conf)
    rec["seconds"] = time.perf_counter() - t0
    return rec, arcs


def undistort_image(image: Array, lam: float, out_scale: float | None = None) -> Array:
    """Undistorted image (same size, principal point at the centre) of a division-model image.

    lam in scaled coordinates (s = max(w, h) / 2); out_scale (px per scaled unit) sets the
    zoom of the pinhole output; the default keeps the full long-side extent at the image's
    middle line visible (s * (1 + lam) for barrel distortion, s otherwise). Pixels without a
    preimage are black."""
    h, w = image.shape[:2]
    c, s = centre_scale(w, h)
    o = (s * (1.0 + lam) if lam < 0 else s) if out_scale is None else out_scale
    return geometry.undistort_image(image, lam, c, s, o, border=0)
