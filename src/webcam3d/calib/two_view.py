"""Two-view self-calibration: F together with one division distortion per camera, then both
focal lengths from F (principal points at the image centres).

Model (per camera, webcam3d.calib.coords): q = (p - c) / s, undistorted (q, 1 + lam |q|^2),
epipolar constraint (q_u_b, 1)^T F_n (q_u_a, 1) = 0 with F_n in scaled coordinates.
The reported `F` acts on *undistorted pinhole pixels* (same f, cx, cy), i.e. the convention of
`webcam3d.camera.fundamental_from_cameras`: x_b^T F x_a = 0 with
x = c + (p - c) / (1 + k_pix |p - c|^2), homogeneous.

Steps of `calibrate_two_view`: LO-RANSAC with the 12-point solver on the distorted Sampson
error (calib.solver, calib.robust); a robust nonlinear refinement of F (rank 2) and both lam
(calib.refine); the distortions from a dominant homography, or from lines where the matches
accept them (calib.pair_distortion); the focal lengths by Bougnoux's formula with their
sensitivity propagated from the refinement (calib.focal), or anchored by a known focal
(calib.anchored).
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass

import cv2
import numpy as np

from webcam3d.calib.anchored import anchored_focals
from webcam3d.calib.coords import centre_scale, corner_r2, distortion_disagreement, lam_lower_bound
from webcam3d.calib.focal import bougnoux_f2, bougnoux_std, focal_pp_sensitivity, principal_axes_distance
from webcam3d.calib.options import TwoViewConf
from webcam3d.calib.pair_distortion import adopt_line_distortion, homography_inliers, refine_homography_distortion
from webcam3d.calib.refine import refine
from webcam3d.calib.robust import bootstrap_focals, bootstrap_spread, ransac_12pt, valid_lam
from webcam3d.calib.solver import SAMPLE_SIZE, sampson_distorted

Array = np.ndarray
log = logging.getLogger(__name__)

__all__ = ["TwoViewConf", "calibrate_two_view", "centre_scale", "bougnoux_f2", "principal_axes_distance",
           "distortion_disagreement"]


@dataclass(frozen=True)
class _Pair:
    """The matches of a pair: pixels, image sizes, scaled coordinates of the finite ones."""

    xa: Array  # [N x 2] distorted pixels, all matches
    xb: Array
    ok: Array  # [N] finite matches
    qa: Array  # [n x 2] scaled distorted coordinates of the finite matches
    qb: Array
    wa: int
    ha: int
    wb: int
    hb: int
    ca: Array  # distortion centres (px)
    cb: Array
    sa: float  # scales (px)
    sb: float
    r2max: tuple[float, float]  # squared radius of the image corner (scaled units)
    lam_bounds: tuple[float, float]  # lam of the refinements, within the physical range

    def pixel_F(self, F: Array) -> Array:
        """F of scaled coordinates -> F of undistorted pinhole pixels, unit norm."""
        Ta = np.array([[1 / self.sa, 0, -self.ca[0] / self.sa], [0, 1 / self.sa, -self.ca[1] / self.sa], [0, 0, 1]])
        Tb = np.array([[1 / self.sb, 0, -self.cb[0] / self.sb], [0, 1 / self.sb, -self.cb[1] / self.sb], [0, 0, 1]])
        Fp = Tb.T @ F @ Ta
        return Fp / np.linalg.norm(Fp)

    def lam_valid(self, la: float, lb: float, conf: TwoViewConf) -> bool:
        """Both division parameters physically valid (robust.valid_lam)."""
        return bool(valid_lam(np.array([la]), self.r2max[0], conf)[0] and valid_lam(np.array([lb]), self.r2max[1], conf)[0])


@dataclass
class _Fit:
    """The pair's current model: F (scaled coordinates), both lam, the refinement that gave it
    (its Jacobian gives the focal's uncertainty), the inliers [n] among the finite matches and
    the Sampson errors [n] (px) of all finite matches."""

    F: Array
    la: float
    lb: float
    ref: dict
    inl: Array
    err: Array


def _coverage(p: Array, width: int, height: int) -> float:
    if len(p) < 3:
        return 0.0
    hull = cv2.convexHull(np.asarray(p, np.float32))
    return float(cv2.contourArea(hull) / (width * height))


def _pct(x: float) -> str:
    return f"{100 * x:.0f} %" if np.isfinite(x) else "no real focal"


def calibrate_two_view(
    xa: Array, xb: Array, size_a: tuple[int, int], size_b: tuple[int, int], conf: TwoViewConf = TwoViewConf(),
    f_known_a: tuple[float, float] | None = None, f_known_b: tuple[float, float] | None = None,
    lam_single_a: float | None = None, lam_single_b: float | None = None,
    lam_lines_a: float | None = None, lam_lines_b: float | None = None,
) -> dict:
    """F with two division distortions and both focal lengths from correspondences.

    xa, xb: [N x 2] distorted pixels (COLMAP convention) in images a and b;
    size_a, size_b: (width, height). Returns the record described in the module docstring:
    F (undistorted-pinhole-pixel convention, x_b^T F x_a = 0), k_a, k_b (SIMPLE_DIVISION),
    k_pix_a, k_pix_b (1/px^2), f_a, f_b, cx/cy, params_a/params_b (f, cx, cy, k), inliers
    (bool list), n_inliers, rms_sampson_px, coverage, focal std, status, reason, seconds.

    f_known_a / f_known_b: optional (f, 1-sigma) in pixels, e.g. a reliable single-view
    focal. They are used only when the two-focal solution from F is impossible or unstable:
    then the anchor's focal is kept and the other camera's focal comes from F given it
    (`focal_source` says which; `f_a_two_view`, `f_b_two_view` keep the pure two-view values).

    lam_single_a / lam_single_b: optional division parameters (scaled coordinates, as `lam`
    of a calib_single.json with status ok, same centre and scale) of an independent single-view
    estimate: when the pair's distortion moves the image corner by more than
    max_distortion_disagreement of the long side differently, the pair is unreliable (a stable
    but wrong F + distortion fit, e.g. absorbing wrong matches).

    lam_lines_a / lam_lines_b: optional division parameters from straight lines over the whole
    image (`lam` of a calib_single.json with enough straight arcs, whatever its focal status).
    The pair's own distortion is poorly determined where F absorbs part of it (the matches may
    cover a part of the image only); a line-based one is adopted for a camera when holding it
    raises the robust Sampson cost of the inliers by less than line_distortion_max_cost_increase
    (`distortion_source_a/b` say which was used).
    """
    t0 = time.perf_counter()
    xa, xb = np.asarray(xa, float), np.asarray(xb, float)
    if xa.ndim != 2 or xa.shape[1] != 2 or xa.shape != xb.shape:
        raise ValueError(f"calibrate_two_view: expected two [N x 2] arrays, got {xa.shape} and {xb.shape}")
    rec = _new_record(len(xa), size_a, size_b, conf)
    ok = np.isfinite(xa).all(1) & np.isfinite(xb).all(1)
    if ok.sum() < max(conf.min_inliers, SAMPLE_SIZE):
        return _done(rec, t0, "failed", f"too few matches ({int(ok.sum())} < {max(conf.min_inliers, SAMPLE_SIZE)})")
    P = _pair(xa, xb, ok, size_a, size_b, conf)
    fit = _epipolar_fit(P, rec, conf)
    if isinstance(fit, str):
        return _done(rec, t0, "failed", fit)
    _record_fit(P, fit, rec)
    _homography_distortion(P, fit, rec, conf)
    if rec["n_inliers"] < conf.min_inliers:
        return _done(rec, t0, "failed", f"too few inliers ({rec['n_inliers']} < {conf.min_inliers})")
    _line_distortion(P, fit, rec, conf, {"a": lam_lines_a, "b": lam_lines_b})
    fa, fb, std, focal = _two_view_focals(P, fit, rec, conf)
    geometry = _geometry_problems(rec, conf)  # problems of the pair's geometry, whatever gives the focal lengths
    lam_single = {"a": lam_single_a, "b": lam_single_b}
    rec["pure"] = _pure_result(P, fit, rec, conf, (fa, fb), std, focal + geometry, lam_single)
    f_known = (f_known_a, f_known_b)
    if focal and (f_known_a is not None or f_known_b is not None):
        fa, fb, focal, notes = _use_anchor(P, fit, rec, conf, f_known, lam_single, (fa, fb), focal)
        geometry += notes
    elif f_known_a is not None or f_known_b is not None:
        focal += _compare_anchor(P, fit, rec, conf, f_known, lam_single, (fa, fb), std)
    _set_focals(P, fit, rec, (fa, fb), std)
    for t, d, problem in _distortion_checks(P, fit.la, fit.lb, lam_single, conf):
        rec[f"distortion_vs_single_{t}_px"] = d
        if problem:
            geometry.append(problem)
    return _verdict(rec, t0, focal, geometry, (fa, fb))


def _new_record(n: int, size_a: tuple[int, int], size_b: tuple[int, int], conf: TwoViewConf) -> dict:
    """The record with every field a failed calibration has."""
    (wa, ha), (wb, hb) = size_a, size_b
    ca, sa = centre_scale(wa, ha)
    cb, sb = centre_scale(wb, hb)
    return {
        "n_matches": int(n),
        "width_a": wa, "height_a": ha, "width_b": wb, "height_b": hb,
        "cx_a": ca[0], "cy_a": ca[1], "cx_b": cb[0], "cy_b": cb[1],
        "scale_a": sa, "scale_b": sb,
        "F": None, "k_a": np.nan, "k_b": np.nan, "k_pix_a": np.nan, "k_pix_b": np.nan,
        "f_a": np.nan, "f_b": np.nan, "f_a_std": np.nan, "f_b_std": np.nan,
        "params_a": None, "params_b": None,
        "n_inliers": 0, "inliers": [], "rms_sampson_px": np.nan,
        "coverage_a": 0.0, "coverage_b": 0.0, "axes_distance": np.nan, "homography_fraction": np.nan,
        "f_a_two_view": np.nan, "f_b_two_view": np.nan, "focal_rel_std": np.nan,
        "focal_pp_sensitivity": np.nan, "focal_bootstrap_spread": [np.nan, np.nan], "focal_source": None, "anchored": None,
        "focal_method_a": None, "focal_method_b": None, "pure": None, "distortion_source_a": None, "distortion_source_b": None,
        "conf": asdict(conf),
    }


def _done(rec: dict, t0: float, status: str, reason: str) -> dict:
    rec["status"], rec["reason"] = status, reason
    rec["seconds"] = time.perf_counter() - t0
    log.info("two-view calibration: %s (%s) in %.2f s", status, reason, rec["seconds"])
    return rec


def _pair(xa: Array, xb: Array, ok: Array, size_a: tuple[int, int], size_b: tuple[int, int], conf: TwoViewConf) -> _Pair:
    (wa, ha), (wb, hb) = size_a, size_b
    ca, sa = centre_scale(wa, ha)
    cb, sb = centre_scale(wb, hb)
    qa_all, qb_all = (xa - ca) / sa, (xb - cb) / sb
    r2max = (corner_r2(wa, ha), corner_r2(wb, hb))
    lam_bounds = (lam_lower_bound(conf.lam_min, max(r2max)), conf.lam_max)
    return _Pair(xa, xb, ok, qa_all[ok], qb_all[ok], wa, ha, wb, hb, ca, cb, sa, sb, r2max, lam_bounds)


def _epipolar_fit(P: _Pair, rec: dict, conf: TwoViewConf) -> _Fit | str:
    """RANSAC, then refine on the inliers, re-select them, refine again (lam within the
    physical range). Returns the fit, or why there is none."""
    best = ransac_12pt(P.qa, P.qb, P.sa, P.sb, P.r2max, conf)
    if best is None:
        return "RANSAC found no valid hypothesis"
    rec["ransac_iters"] = best["iters"]
    inl = best["inliers"]
    if inl.sum() < conf.min_inliers:
        return f"too few inliers ({int(inl.sum())} < {conf.min_inliers})"
    F, la, lb = best["F"], best["lam_a"], best["lam_b"]
    for _ in range(2):
        ref = refine(F, la, lb, P.qa[inl], P.qb[inl], P.sa, P.sb, conf.threshold_px, P.lam_bounds)
        F, la, lb = ref["F"], ref["lam_a"], ref["lam_b"]
        err = sampson_distorted(F, la, lb, P.qa, P.qb, P.sa, P.sb)
        inl = err < conf.threshold_px
        if inl.sum() < conf.min_inliers:
            return f"too few inliers after refinement ({int(inl.sum())})"
    ref = refine(F, la, lb, P.qa[inl], P.qb[inl], P.sa, P.sb, conf.threshold_px, P.lam_bounds)
    F, la, lb = ref["F"], ref["lam_a"], ref["lam_b"]
    if not P.lam_valid(la, lb, conf):
        rec["lam_a"], rec["lam_b"] = la, lb
        return f"refined distortion out of the physical range (lam_a={la:.3g}, lam_b={lb:.3g})"
    err = sampson_distorted(F, la, lb, P.qa, P.qb, P.sa, P.sb)
    return _Fit(F, la, lb, ref, err < conf.threshold_px, err)


def _set_model(P: _Pair, fit: _Fit, rec: dict) -> None:
    """The record's F, distortion and Sampson fields from the current fit."""
    rec["rms_sampson_px"] = float(np.sqrt(np.mean(fit.err[fit.inl] ** 2)))
    rec["lam_a"], rec["lam_b"] = fit.la, fit.lb
    rec["k_pix_a"], rec["k_pix_b"] = fit.la / P.sa**2, fit.lb / P.sb**2
    rec["F"], rec["F_scaled"] = P.pixel_F(fit.F), fit.F
    rec["axes_distance"] = principal_axes_distance(fit.F)


def _record_fit(P: _Pair, fit: _Fit, rec: dict) -> None:
    """Inliers (of all matches), model and coverage of the epipolar fit."""
    full_inl = np.zeros(len(P.xa), bool)
    full_inl[np.flatnonzero(P.ok)[fit.inl]] = True
    rec["inliers"] = full_inl.tolist()
    rec["n_inliers"] = int(fit.inl.sum())
    _set_model(P, fit, rec)
    rec["coverage_a"] = _coverage(P.xa[full_inl], P.wa, P.ha)
    rec["coverage_b"] = _coverage(P.xb[full_inl], P.wb, P.hb)


def _refit_held(P: _Pair, fit: _Fit, rec: dict, conf: TwoViewConf, F: Array, la: float, lb: float) -> None:
    """F refit from F on the inliers with the distortions la, lb held; the fit and the record's
    model fields follow."""
    ref = refine(F, la, lb, P.qa[fit.inl], P.qb[fit.inl], P.sa, P.sb, conf.threshold_px, P.lam_bounds, fixed_lam=True)
    fit.F, fit.la, fit.lb, fit.ref = ref["F"], la, lb, ref
    fit.err = sampson_distorted(fit.F, la, lb, P.qa, P.qb, P.sa, P.sb)
    _set_model(P, fit, rec)


def _homography_candidate(P: _Pair, fit: _Fit, conf: TwoViewConf, thr_px: float) -> tuple[dict, Array]:
    """One homography with its own distortions fitted to (at most 600 of) the inliers, from the
    pair's distortions or none, whichever fits better, and the inliers it explains within thr_px."""
    sub = np.flatnonzero(fit.inl)
    sub = np.random.default_rng(conf.seed).choice(sub, min(len(sub), 600), replace=False)  # a check: 600 are plenty
    cands = [refine_homography_distortion(P.qa[sub], P.qb[sub], l0a, l0b, P.sa, P.sb, conf.threshold_px, P.lam_bounds)
             for l0a, l0b in ((fit.la, fit.lb), (0.0, 0.0))]
    hd = min(cands, key=lambda h: h["cost"])
    return hd, homography_inliers(P.qa[fit.inl], P.qb[fit.inl], hd["lam_a"], hd["lam_b"], P.sa, P.sb, thr_px, conf.seed)


def _homography_refit(P: _Pair, fit: _Fit, conf: TwoViewConf, hd: dict, hmask: Array) -> dict:
    """The homography distortions refitted on the inliers nearest to it (within
    homography_fit_px when enough are, else hmask)."""
    qa, qb = P.qa[fit.inl], P.qb[fit.inl]
    hsel = hmask
    if conf.homography_fit_px > 0:
        hsel = homography_inliers(qa, qb, hd["lam_a"], hd["lam_b"], P.sa, P.sb, conf.homography_fit_px, conf.seed)
        hsel = hsel if hsel.sum() >= conf.min_inliers else hmask
    return refine_homography_distortion(qa[hsel], qb[hsel], hd["lam_a"], hd["lam_b"], P.sa, P.sb,
                                        min(conf.threshold_px, conf.homography_fit_px or conf.threshold_px), P.lam_bounds)


def _homography_distortion(P: _Pair, fit: _Fit, rec: dict, conf: TwoViewConf) -> None:
    """Fraction of the inliers one homography explains; when it dominates, both distortions
    from the homography (F refit with them held). The epipolar distortions are unreliable
    exactly then, so the fraction is also judged with the homography's own distortions."""
    hthr = 2 * conf.threshold_px
    hmask = homography_inliers(P.qa[fit.inl], P.qb[fit.inl], fit.la, fit.lb, P.sa, P.sb, hthr, conf.seed)
    rec["distortion_source"] = "fundamental"
    hd = None
    if conf.homography_distortion:
        hd, hm2 = _homography_candidate(P, fit, conf, hthr)
        if hm2.mean() > hmask.mean():
            hmask = hm2
    rec["homography_fraction"] = float(hmask.mean())
    if hd is None or not (rec["homography_fraction"] > conf.max_homography_fraction and hmask.sum() >= conf.min_inliers):
        return
    hd = _homography_refit(P, fit, conf, hd, hmask)
    rec["homography_distortion"] = {k: hd[k] for k in ("lam_a", "lam_b", "lam_std", "rms_px")}
    if hd["rms_px"] < 2 * conf.threshold_px and P.lam_valid(hd["lam_a"], hd["lam_b"], conf):
        _refit_held(P, fit, rec, conf, fit.F, hd["lam_a"], hd["lam_b"])
        rec["distortion_source"] = (f"homography: one homography explains {rec['homography_fraction']:.0%} of the inliers, "
                                    f"distortions from it (rms {hd['rms_px']:.2f} px), F refit with them held")


def _line_distortion(P: _Pair, fit: _Fit, rec: dict, conf: TwoViewConf, lines: dict) -> None:
    """Adopt the line-based distortions (lines = {"a": lam or None, "b": ...}) the inliers
    accept (F refit with them held)."""
    rec["distortion_source_a"] = rec["distortion_source_b"] = "pair"
    if not (conf.line_distortion_max_cost_increase > 0 and any(v is not None and np.isfinite(v) for v in lines.values())):
        return
    ad = adopt_line_distortion(fit.F, fit.la, fit.lb, P.qa[fit.inl], P.qb[fit.inl], P.sa, P.sb, conf.threshold_px, lines,
                               conf.line_distortion_max_cost_increase, P.r2max, conf)
    rec["line_distortion"] = {k: v for k, v in ad.items() if k != "F"}
    if ad["adopted"]:
        for t in ad["adopted"]:
            rec[f"distortion_source_{t}"] = "lines (single view)"
        _refit_held(P, fit, rec, conf, ad["F"], ad["lam_a"], ad["lam_b"])


def _geometry_problems(rec: dict, conf: TwoViewConf) -> list[str]:
    """Problems of the pair's geometry (coverage, dominant homography)."""
    geometry = []
    if min(rec["coverage_a"], rec["coverage_b"]) < conf.min_coverage:
        geometry.append(f"inliers cover only {min(rec['coverage_a'], rec['coverage_b']):.1%} of an image")
    if rec["homography_fraction"] > conf.max_homography_fraction:
        geometry.append(f"scene nearly planar or distant: one homography explains {rec['homography_fraction']:.0%} "
                        "of the inliers, F and focal lengths are ill-conditioned")
    return geometry


def _two_view_focals(P: _Pair, fit: _Fit, rec: dict, conf: TwoViewConf) -> tuple[float, float, Array, list[str]]:
    """Both focals (px, NaN where f^2 <= 0) from F by Bougnoux's formula, their 1-sigma
    (scaled units) and the problems of this two-focal solution: (f_a, f_b, std [2], problems)."""
    f2a, f2b = bougnoux_f2(fit.F)
    std, _fq = bougnoux_std(fit.ref)
    fa = np.sqrt(f2a) * P.sa if f2a > 0 else np.nan
    fb = np.sqrt(f2b) * P.sb if f2b > 0 else np.nan
    rec["f_a_two_view"], rec["f_b_two_view"] = fa, fb
    if not (f2a > 0 and f2b > 0):
        focal = [f"focal from F impossible (f_a^2={f2a:.3g}, f_b^2={f2b:.3g} in scaled units)"]
        rel = np.inf
    else:
        rec["f_a_two_view_std"], rec["f_b_two_view_std"] = std[0] * P.sa, std[1] * P.sb
        rel, focal = _focal_stability(P, fit, rec, conf, np.sqrt([f2a, f2b]), std)
    rec["focal_rel_std"] = rel
    rec["focal_source"] = "two-view"
    return fa, fb, std, focal


def _focal_stability(P: _Pair, fit: _Fit, rec: dict, conf: TwoViewConf, f0: Array, std: Array) -> tuple[float, list[str]]:
    """Checks of real two-view focals f0 [2] (scaled units) with 1-sigma std: coplanar axes,
    relative 1-sigma, principal-point sensitivity, bootstrap spread. Returns (relative
    1-sigma, problems)."""
    focal = []
    rel = float(max(std[0] / f0[0], std[1] / f0[1]))
    if rec["axes_distance"] < conf.min_axes_distance:
        focal.append(f"optical axes nearly coplanar (principal-point epipolar distance {rec['axes_distance']:.3g})")
    if not np.isfinite(rel) or rel > conf.max_rel_focal_std:
        focal.append(f"focal from F unstable (relative 1-sigma {rel:.2f} > {conf.max_rel_focal_std})")
    pp = focal_pp_sensitivity(fit.F, conf.pp_radius_frac * max(P.wa, P.ha) / P.sa, conf.pp_radius_frac * max(P.wb, P.hb) / P.sb)
    rec["focal_pp_sensitivity"] = pp
    if pp > conf.max_pp_sensitivity:
        focal.append(f"focal depends on the unknown principal points: moving them by {100 * conf.pp_radius_frac:.0f} % of the "
                     f"image size changes a focal by {'more than 100' if not np.isfinite(pp) else f'{100 * pp:.0f}'} %")
    if conf.n_bootstrap > 0:
        spread = bootstrap_spread(bootstrap_focals(P.qa[fit.inl], P.qb[fit.inl], fit.la, fit.lb, conf.n_bootstrap, conf.seed), f0)
        rec["focal_bootstrap_spread"] = spread.tolist()
        if spread.max() > conf.max_bootstrap_spread:
            focal.append(f"focal from F not stable under resampling the inliers (bootstrap spread "
                         f"{_pct(spread[0])} / {_pct(spread[1])})")
    return rel, focal


def _distortion_checks(P: _Pair, la: float, lb: float, lam_single: dict, conf: TwoViewConf) -> list[tuple[str, float, str]]:
    """Per camera with a single-view lam: (camera, pixels between the two models' undistorted
    image corners, the problem when above max_distortion_disagreement of the long side or '')."""
    out = []
    for t, lam_t, w_, h_ in (("a", la, P.wa, P.ha), ("b", lb, P.wb, P.hb)):
        lam_s = lam_single[t]
        if lam_s is None or not np.isfinite(lam_s):
            continue
        d = distortion_disagreement(lam_t, lam_s, w_, h_)
        bad = d > conf.max_distortion_disagreement * max(w_, h_)
        out.append((t, d, f"distortion of camera {t} disagrees with its single-view estimate (image corner {d:.0f} px apart)"
                    if bad else ""))
    return out


def _pure_result(P: _Pair, fit: _Fit, rec: dict, conf: TwoViewConf, f: tuple[float, float], std: Array,
                 problems: list[str], lam_single: dict) -> dict:
    """The pure two-view result (both focals from F alone), whatever an anchor does later."""
    fa, fb = f
    la, lb = fit.la, fit.lb
    pure_ok = np.isfinite(fa) and np.isfinite(fb)
    problems = problems + [p for _t, _d, p in _distortion_checks(P, la, lb, lam_single, conf) if p]
    return {
        "status": "failed" if not pure_ok else ("unreliable" if problems else "ok"),
        "reason": "; ".join(problems) or "ok",
        "f_a": fa, "f_b": fb,
        "f_a_std": std[0] * P.sa if pure_ok else np.nan, "f_b_std": std[1] * P.sb if pure_ok else np.nan,
        "lam_a": la, "lam_b": lb, "k_pix_a": la / P.sa**2, "k_pix_b": lb / P.sb**2,
        "k_a": la * (fa / P.sa) ** 2 if pure_ok else np.nan, "k_b": lb * (fb / P.sb) ** 2 if pure_ok else np.nan,
        "F": rec["F"],
    }


def _anchor(P: _Pair, fit: _Fit, conf: TwoViewConf, f_known: tuple, lam_single: dict) -> dict:
    """anchored_focals on the inliers; a known camera's single-view distortion is held."""
    held = (lam_single["a"] if f_known[0] is not None else None, lam_single["b"] if f_known[1] is not None else None)
    return anchored_focals(fit.ref, fit.F, P.sa, P.sb, f_known[0], f_known[1], conf,
                           (P.qa[fit.inl], P.qb[fit.inl], conf.threshold_px, P.lam_bounds), held)


def _use_anchor(P: _Pair, fit: _Fit, rec: dict, conf: TwoViewConf, f_known: tuple, lam_single: dict,
                f: tuple[float, float], focal: list[str]) -> tuple[float, float, list[str], list[str]]:
    """The two-focal solution failed a check: the anchored focals (and, when refined with the
    known focal, its distortions and F) replace it where they are ok.
    Returns (f_a, f_b, focal problems, notes on the geometry)."""
    anch = _anchor(P, fit, conf, f_known, lam_single)
    rec["anchored"] = anch
    if not anch["ok"]:
        return f[0], f[1], focal + [f"anchored focal not usable either ({anch['reason']})"], []
    if anch.get("refined"):
        fit.la, fit.lb = anch["lam_a"], anch["lam_b"]
        rec["lam_a"], rec["lam_b"] = fit.la, fit.lb
        rec["k_pix_a"], rec["k_pix_b"] = fit.la / P.sa**2, fit.lb / P.sb**2
        rec["F_two_view"], rec["F"] = rec["F"], P.pixel_F(anch.pop("F_scaled"))
    rec["focal_source"] = anch["source"]
    return anch["f_a"], anch["f_b"], [], [f"two-view focal not used ({'; '.join(focal)}); {anch['source']}"]


def _compare_anchor(P: _Pair, fit: _Fit, rec: dict, conf: TwoViewConf, f_known: tuple, lam_single: dict,
                    f: tuple[float, float], std: Array) -> list[str]:
    """The two-focal solution passed its checks: the anchored focals are kept for comparison,
    and a two-view focal they contradict (3 sigma) is a problem. Returns the problems."""
    anch = _anchor(P, fit, conf, f_known, lam_single)
    anch.pop("F_scaled", None)
    rec["anchored"] = anch
    problems = []
    if anch["ok"]:
        for t, fp, sp in (("a", f[0], std[0] * P.sa), ("b", f[1], std[1] * P.sb)):
            d = abs(fp - anch[f"f_{t}"])
            if d > 3.0 * np.hypot(sp, anch[f"f_{t}_std"]):
                problems.append(f"two-view focal of camera {t} ({fp:.0f} px) contradicts the anchored one ({anch[f'f_{t}']:.0f} px)")
    return problems


def _set_focals(P: _Pair, fit: _Fit, rec: dict, f: tuple[float, float], std: Array) -> None:
    """Where each focal comes from, and the focal, distortion and parameter fields."""
    fa, fb = f
    if rec["focal_source"] == "two-view":
        rec["focal_method_a"] = rec["focal_method_b"] = "two_view" if np.isfinite(fa) and np.isfinite(fb) else None
    else:
        known = rec["anchored"]["known"]
        rec[f"focal_method_{known}"] = "single_view"
        rec[f"focal_method_{'b' if known == 'a' else 'a'}"] = "from_F_given_other"
    if not (np.isfinite(fa) and np.isfinite(fb)):
        return
    rec["f_a"], rec["f_b"] = fa, fb
    rec["f_a_std"], rec["f_b_std"] = (std[0] * P.sa, std[1] * P.sb) if rec["focal_source"] == "two-view" else (
        rec["anchored"]["f_a_std"], rec["anchored"]["f_b_std"])
    rec["k_a"], rec["k_b"] = fit.la * (fa / P.sa) ** 2, fit.lb * (fb / P.sb) ** 2
    rec["params_a"] = [fa, P.ca[0], P.ca[1], rec["k_a"]]
    rec["params_b"] = [fb, P.cb[0], P.cb[1], rec["k_b"]]


def _verdict(rec: dict, t0: float, focal: list[str], geometry: list[str], f: tuple[float, float]) -> dict:
    """Status and reason from the focal and geometry problems."""
    problems = focal + geometry
    if not (np.isfinite(f[0]) and np.isfinite(f[1])):
        return _done(rec, t0, "failed", "; ".join(problems + ["F and distortions kept, no focal lengths"]))
    if focal or any(not g.startswith("two-view focal not used") for g in geometry):
        return _done(rec, t0, "unreliable", "; ".join(problems))
    note = f" ({geometry[0]})" if geometry else ""
    return _done(rec, t0, "ok", f"{rec['n_inliers']}/{rec['n_matches']} inliers, rms {rec['rms_sampson_px']:.2f} px{note}")
