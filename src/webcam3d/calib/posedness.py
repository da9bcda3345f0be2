"""How well posed is "both focal lengths from F" for a camera pair? Ground-truth diagnostics.

Bougnoux's formula needs the principal points; webcams do not give them, so the two-view
calibration assumes the image centres. These functions measure, from the *true* cameras, how
much an ideal two-view method would be off anyway:

- `bougnoux_focals_px`: focal lengths (px) from a pinhole-pixel F under assumed principal points;
- `pp_tolerance_px`: the smallest principal-point error (px, both cameras, worst direction)
  that moves a focal from the exact F by `rel` (e.g. 5 %);
- `noise_focal_error`: focal errors (%) from F fitted by the normalised 8-point method to exact
  correspondences of given 3D points plus pixel noise (true principal points, no distortion:
  an optimistic bound for any real method).

`focal_from_f_conditioning` bundles them into a record with a verdict
(`meant_to_fail` and a `reason`) used by benchmarks/calibration.py to decide which twins are
expected to fail the two-view focal target.
"""

from __future__ import annotations

import cv2
import numpy as np

from webcam3d.calib.coords import centre_scale
from webcam3d.calib.focal import bougnoux_f2, principal_axes_distance
from webcam3d.camera import Camera, fundamental_from_cameras

Array = np.ndarray


def _scaled(F: Array, pp_a: Array, s_a: float, pp_b: Array, s_b: float) -> Array:
    """F (x_b^T F x_a = 0, pixels) in coordinates q = (x - pp) / s of each image, unit norm."""
    Ta = np.array([[s_a, 0, pp_a[0]], [0, s_a, pp_a[1]], [0, 0, 1.0]])
    Tb = np.array([[s_b, 0, pp_b[0]], [0, s_b, pp_b[1]], [0, 0, 1.0]])
    Fs = Tb.T @ F @ Ta
    return Fs / np.linalg.norm(Fs)


def bougnoux_focals_px(F: Array, pp_a: Array, pp_b: Array, size_a: tuple[int, int], size_b: tuple[int, int]) -> tuple[float, float, float]:
    """(f_a, f_b, axes distance) from a pinhole-pixel F with assumed principal points pp_a, pp_b
    (px). f is NaN where f^2 <= 0; the axes distance is in scaled units (s = long side / 2)."""
    s_a, s_b = centre_scale(*size_a)[1], centre_scale(*size_b)[1]
    Fs = _scaled(np.asarray(F, float), np.asarray(pp_a, float), s_a, np.asarray(pp_b, float), s_b)
    f2a, f2b = bougnoux_f2(Fs)
    fa = float(np.sqrt(f2a) * s_a) if f2a > 0 else float("nan")
    fb = float(np.sqrt(f2b) * s_b) if f2b > 0 else float("nan")
    return fa, fb, principal_axes_distance(Fs)


def _worst_rel_change(F: Array, pp_a: Array, pp_b: Array, size_a, size_b, f_ref: tuple[float, float], r: float, n_dir: int = 8) -> float:
    """Largest relative focal change (either camera) when both principal points move by r px
    (n_dir x n_dir directions); inf where f^2 <= 0 for some direction."""
    th = np.linspace(0, 2 * np.pi, n_dir, endpoint=False)
    d = r * np.column_stack([np.cos(th), np.sin(th)])
    worst = 0.0
    for da in d:
        for db in d:
            fa, fb, _ = bougnoux_focals_px(F, pp_a + da, pp_b + db, size_a, size_b)
            for f, f0 in ((fa, f_ref[0]), (fb, f_ref[1])):
                worst = max(worst, abs(f / f0 - 1.0) if np.isfinite(f) else np.inf)
    return worst


def pp_tolerance_px(F: Array, pp_a: Array, pp_b: Array, size_a: tuple[int, int], size_b: tuple[int, int],
                    f_ref: tuple[float, float], rel: float = 0.05, r_max: float = 200.0) -> float:
    """Smallest principal-point error r (px, both cameras, worst of 8 x 8 directions) at which
    a focal from the exact F changes by more than `rel` relative to f_ref (bisection on r;
    r_max when never)."""
    pp_a, pp_b = np.asarray(pp_a, float), np.asarray(pp_b, float)
    if _worst_rel_change(F, pp_a, pp_b, size_a, size_b, f_ref, r_max) <= rel:
        return r_max
    lo, hi = 0.0, r_max
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        if _worst_rel_change(F, pp_a, pp_b, size_a, size_b, f_ref, mid) > rel:
            hi = mid
        else:
            lo = mid
    return hi


def noise_focal_error(cam_a: Camera, cam_b: Camera, X: Array, noise_px: float = 0.5, trials: int = 50,
                      seed: int = 0) -> Array:
    """Relative focal errors [trials x 2] (NaN where f^2 <= 0) of the normalised 8-point F on
    exact pinhole projections of the world points X [N x 3] plus Gaussian noise (px), with the
    true principal points: the precision an ideal two-view method could reach."""
    rng = np.random.default_rng(seed)
    ia, ib = cam_a.intrinsics, cam_b.intrinsics
    xa = (ia.K @ cam_a.pose.transform(X).T).T
    xb = (ib.K @ cam_b.pose.transform(X).T).T
    xa, xb = xa[:, :2] / xa[:, 2:], xb[:, :2] / xb[:, 2:]
    out = np.full((trials, 2), np.nan)
    for t in range(trials):
        na = xa + rng.normal(0, noise_px, xa.shape)
        nb = xb + rng.normal(0, noise_px, xb.shape)
        F, _ = cv2.findFundamentalMat(na, nb, cv2.FM_8POINT)
        if F is None or F.shape != (3, 3):
            continue
        fa, fb, _ = bougnoux_focals_px(F, (ia.cx, ia.cy), (ib.cx, ib.cy), (ia.width, ia.height), (ib.width, ib.height))
        out[t] = [fa / ia.f - 1.0, fb / ib.f - 1.0]
    return out


def focal_from_f_conditioning(cam_a: Camera, cam_b: Camera, X: Array | None = None, *, target: float = 0.05,
                              noise_px: float = 0.5, trials: int = 50, plausible_pp_px: float | None = None,
                              seed: int = 0) -> dict:
    """Ground-truth conditioning of focal-from-F for a pair, and a verdict.

    X: [N x 3] world points seen by both cameras (e.g. from the rendered depth), or None to
    skip the noise test. plausible_pp_px: the principal-point error a webcam's unknown
    principal point plausibly has (default 1 % of the larger image width).
    The pair is `meant_to_fail` (the two-view focal target `target` is out of reach of any
    method that assumes centred principal points) when either
    - the exact F with centred principal points gives a focal error above `target`, or
    - noise_px noise on the given points gives a median focal error above `target` (or no
      points are given: nothing to match, nothing to calibrate).
    Separately, `pp_robust` says whether a principal-point error up to `plausible_pp_px` keeps
    the focal within `target`: where it does not, the pair is well posed only because the twin's
    principal points are exactly where the method assumes them (not so for a real webcam), and
    the two-view calibration reports such a pair as unreliable (TwoViewConf.max_pp_sensitivity).
    Returns a JSON-able dict (errors in %, distances in scaled units, tolerance in px)."""
    ia, ib = cam_a.intrinsics, cam_b.intrinsics
    size_a, size_b = (ia.width, ia.height), (ib.width, ib.height)
    F = fundamental_from_cameras(cam_a, cam_b)
    pp_a, pp_b = np.array([ia.cx, ia.cy]), np.array([ib.cx, ib.cy])
    ca, cb = centre_scale(*size_a)[0], centre_scale(*size_b)[0]
    fa_t, fb_t, ax_t = bougnoux_focals_px(F, pp_a, pp_b, size_a, size_b)
    fa_c, fb_c, ax_c = bougnoux_focals_px(F, ca, cb, size_a, size_b)
    err = lambda f, f0: 100.0 * abs(f / f0 - 1.0) if np.isfinite(f) else float("inf")  # noqa: E731
    plausible = plausible_pp_px if plausible_pp_px is not None else 0.01 * max(ia.width, ib.width)
    rec = {
        "axes_distance_true_pp": ax_t, "axes_distance_centred_pp": ax_c,
        "focal_err_true_pp": [err(fa_t, ia.f), err(fb_t, ib.f)],
        "focal_err_centred_pp": [err(fa_c, ia.f), err(fb_c, ib.f)],
        "pp_offset_px": [float(np.hypot(*(pp_a - ca))), float(np.hypot(*(pp_b - cb)))],
        "pp_tolerance_px": pp_tolerance_px(F, pp_a, pp_b, size_a, size_b, (ia.f, ib.f), target),
        "plausible_pp_error_px": plausible,
        "optical_axes_angle_deg": float(np.degrees(np.arccos(np.clip(cam_a.pose.R[2] @ cam_b.pose.R[2], -1, 1)))),
        "noise_px": noise_px, "n_points": 0 if X is None else int(len(X)),
        "noise_focal_err_median": [float("nan")] * 2, "noise_f2_negative": [float("nan")] * 2,
    }
    reasons = []
    if max(rec["focal_err_centred_pp"]) > 100 * target:
        reasons.append(f"exact F with centred principal points gives focal errors {rec['focal_err_centred_pp'][0]:.1f} % / "
                       f"{rec['focal_err_centred_pp'][1]:.1f} % (principal points {rec['pp_offset_px'][0]:.1f} / "
                       f"{rec['pp_offset_px'][1]:.1f} px off centre)")
    if X is None or len(X) < 8:
        reasons.append(f"fewer than 8 scene points seen by both cameras at our match locations ({rec['n_points']})")
    else:
        e = noise_focal_error(cam_a, cam_b, np.asarray(X, float), noise_px, trials, seed)
        bad = ~np.isfinite(e)
        med = np.nanmedian(np.where(bad, np.inf, np.abs(e)), axis=0) * 100.0
        rec["noise_focal_err_median"] = med.tolist()
        rec["noise_f2_negative"] = bad.mean(0).tolist()
        if max(med) > 100 * target:
            reasons.append(f"{noise_px} px noise on {len(X)} exact matches gives median focal errors {med[0]:.1f} % / "
                           f"{med[1]:.1f} % even with the true principal points")
    rec["pp_robust"] = bool(rec["pp_tolerance_px"] >= plausible)
    rec["pp_note"] = (f"a principal-point error of {rec['pp_tolerance_px']:.1f} px (plausible for a webcam: up to {plausible:.0f} px) "
                      f"moves a focal from the exact F by {100 * target:.0f} %") if not rec["pp_robust"] else "robust to the principal point"
    rec["meant_to_fail"] = bool(reasons)
    rec["reason"] = "; ".join(reasons) if reasons else "focal from F well posed with the twin's own principal points"
    return rec


__all__ = ["bougnoux_focals_px", "pp_tolerance_px", "noise_focal_error", "focal_from_f_conditioning"]
