"""Verification of one pair: points or a MATCHES table in, the verified matches and a JSON
record out; the rule entry and the summary table of the records."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from webcam3d.camera import Intrinsics
from webcam3d.geometry import sampson_distance
from webcam3d.matching import empty_matches, matches_array
from webcam3d.verification.assessment import assess
from webcam3d.verification.estimation import ReliabilityConf, VerifyConf, estimate_fundamental

log = logging.getLogger(__name__)
Array = np.ndarray


@dataclass
class Verification:
    """Result of `verify`: F [3 x 3] (None if failed), inlier mask [N] over the tentatives."""

    F: Array | None
    inliers: Array
    status: str
    reason: str
    confidence: float
    checks: dict
    seconds: float

    @property
    def f_status(self) -> str:
        """"ok" when F is determined by the inliers, "degenerate" when one homography explains
        them (planar/distant scene, pure rotation, identical views), "unstable" when its
        epipoles move under resampling, "none" when no F was found."""
        return (self.checks.get("degeneracy") or {}).get("f_status", "none")

    @property
    def n_inliers(self) -> int:
        return int(self.inliers.sum())


def verify_points(xa: Array, xb: Array, size_a: tuple[int, int], size_b: tuple[int, int],
                  conf: VerifyConf) -> Verification:
    """Estimate and assess F from correspondences xa, xb [N x 2] (pixels of images of
    size_a, size_b = (width, height), already undistorted if a calibration is used)."""
    t0 = time.perf_counter()
    xa, xb = np.asarray(xa, float).reshape(-1, 2), np.asarray(xb, float).reshape(-1, 2)
    if len(xa) != len(xb):
        raise ValueError(f"verify_points: {len(xa)} points in a but {len(xb)} in b")
    n = len(xa)
    ok = np.isfinite(xa).all(1) & np.isfinite(xb).all(1)
    if n < conf.min_tentatives or ok.sum() < conf.min_tentatives:
        return Verification(None, np.zeros(n, bool), "failed",
                            f"{int(ok.sum())} tentative matches (< {conf.min_tentatives}): no overlap found",
                            0.0, {"n_tentative": n, "n_inliers": 0}, time.perf_counter() - t0)
    F, mask_ok = estimate_fundamental(xa[ok], xb[ok], conf)
    if F is None:
        return Verification(None, np.zeros(n, bool), "failed", f"{conf.estimator} found no fundamental matrix",
                            0.0, {"n_tentative": n, "n_inliers": 0}, time.perf_counter() - t0)
    status, reason, confidence, checks, confirmed = assess(xa[ok], xb[ok], F, mask_ok, size_a, size_b, conf)
    inliers = np.zeros(n, bool)
    inliers[np.flatnonzero(ok)] = confirmed
    return Verification(F, inliers, status, reason, confidence, checks, time.perf_counter() - t0)


def verify_matches(m: pd.DataFrame, size_a: tuple[int, int], size_b: tuple[int, int], conf: VerifyConf,
                   intr_a: Intrinsics | None = None, intr_b: Intrinsics | None = None) -> tuple[pd.DataFrame, dict]:
    """Verify tentative matches (MATCHES table, distorted pixels) of images of size (w, h).

    With both intrinsics given, points are undistorted first and F is in undistorted pixels.
    Returns (inlier matches as a MATCHES table in distorted pixels, with an extra column
    `sampson_px`; record dict for JSON: F, frame, status, reason, confidence, n_inliers,
    n_tentative, checks, seconds, estimator, threshold_px)."""
    xa, xb = matches_array(m)
    use_calib = intr_a is not None and intr_b is not None
    if use_calib:
        xa_u, xb_u = intr_a.undistort_pixels(xa), intr_b.undistort_pixels(xb)
    else:
        xa_u, xb_u = xa, xb
    v = verify_points(xa_u, xb_u, size_a, size_b, conf)
    out = m.loc[v.inliers].reset_index(drop=True) if len(m) else empty_matches()
    out["sampson_px"] = sampson_distance(v.F, xa_u[v.inliers], xb_u[v.inliers]) if v.F is not None else np.zeros(len(out))
    deg = v.checks.get("degeneracy") or {"f_status": "none", "f_reason": "no F estimated", "H": None,
                                         "homography_fraction": None, "zero_parallax": False}
    record = {
        "estimator": conf.estimator,
        "threshold_px": conf.threshold_px,
        "status": v.status,
        "reason": v.reason,
        "confidence": v.confidence,
        "n_tentative": len(m),
        "n_inliers": v.n_inliers,
        "F": v.F,
        "frame": "undistorted" if use_calib else "distorted",
        "intrinsics_a": intr_a.params if use_calib else None,
        "intrinsics_b": intr_b.params if use_calib else None,
        "checks": {key: val for key, val in v.checks.items() if key != "degeneracy"},
        "seconds": v.seconds,
        # F degeneracy (status and F above keep their meaning): consumers of F check f_status;
        # H is in the same pixels (frame) as F
        "f_status": deg["f_status"],
        "f_reason": deg["f_reason"],
        "homography_fraction": deg["homography_fraction"],
        "zero_parallax": deg["zero_parallax"],
        "H": deg["H"],
    }
    return out, record


def usable_F(rec: dict | None, allow: tuple[str, ...] = ("ok",)) -> Array | None:
    """F [3 x 3] of a verified_{matcher}_{estimator}.json record when its matches are reliable
    (status "ok") and F itself is determined (f_status in `allow`; records written before
    f_status existed count as "ok"), else None. Its pixels are rec["frame"]."""
    if not rec or rec.get("status") != "ok" or rec.get("F") is None:
        return None
    if rec.get("f_status", "ok") not in allow:
        return None
    return np.asarray(rec["F"], float).reshape(3, 3)


def conf_from_dict(d: dict | None, estimator: str) -> VerifyConf:
    """`verification` config section (+ estimator wildcard) -> VerifyConf. Keys other than
    the VerifyConf fields (e.g. use_calibration, draw_max) are ignored here."""
    d = dict(d or {})
    rel = ReliabilityConf(**(d.get("reliability") or {}))
    fields = {k: d[k] for k in ("threshold_px", "confidence", "max_iters", "min_tentatives", "seed") if k in d}
    return VerifyConf(estimator=estimator, reliability=rel, **fields)


def intrinsics_from_calib(rec: dict | None, size: tuple[int, int]) -> Intrinsics | None:
    """Intrinsics from a calib_single.json record (keys status, f, cx, cy, k) when its status
    is "ok" and f is finite and positive; else None (verification then uses raw pixels)."""
    if not rec or rec.get("status") != "ok":
        return None
    try:
        f, cx, cy, k = (float(rec[key]) for key in ("f", "cx", "cy", "k"))
    except (KeyError, TypeError, ValueError):
        return None
    if not (np.isfinite([f, cx, cy, k]).all() and f > 0):
        return None
    return Intrinsics(int(size[0]), int(size[1]), f, cx, cy, k)


def main(conf: dict, estimator: str, matches: str | Path, image_a: str | Path, image_b: str | Path,
         output: str | Path, record_output: str | Path, figure_output: str | Path | None = None,
         calib_a: str | Path | None = None, calib_b: str | Path | None = None) -> Path:
    """Verify one pair's tentative matches. Writes the inlier matches (MATCHES + sampson_px,
    distorted pixels), the JSON record (see verify_matches; plus calibration sources) and a
    PNG of the verified matches. Calibration is used when both calib files are given, have
    status "ok", and conf["use_calibration"] is true (default)."""
    from webcam3d import io
    from webcam3d.matching import draw_matches
    from webcam3d.schemas import MATCHES

    m = io.read_table(matches, MATCHES)
    img_a, img_b = io.read_image(image_a), io.read_image(image_b)
    size_a, size_b = (img_a.shape[1], img_a.shape[0]), (img_b.shape[1], img_b.shape[0])
    intr_a = intr_b = None
    if (conf or {}).get("use_calibration", True) and calib_a and calib_b:
        intr_a = intrinsics_from_calib(io.read_json(calib_a), size_a)
        intr_b = intrinsics_from_calib(io.read_json(calib_b), size_b)
        if intr_a is None or intr_b is None:
            intr_a = intr_b = None
    vconf = conf_from_dict(conf, estimator)
    out, rec = verify_matches(m, size_a, size_b, vconf, intr_a, intr_b)
    rec |= {"matches": str(matches), "calibration": [str(calib_a), str(calib_b)] if intr_a else None}
    log.info("%s %s: %s (%s), %d of %d verified, confidence %.2f, F %s, %.1f s", matches, estimator, rec["status"],
             rec["reason"], rec["n_inliers"], rec["n_tentative"], rec["confidence"], rec["f_status"], rec["seconds"])
    if figure_output:
        title = f"{estimator}: {rec['n_inliers']}/{rec['n_tentative']} {rec['status']} conf {rec['confidence']:.2f}"
        title += f", F {rec['f_status']}" if rec["f_status"] != "ok" else ""
        io.write_image(draw_matches(img_a, img_b, out, max_lines=int((conf or {}).get("draw_max", 300)),
                                    title=title), figure_output)
    io.write_json(rec, record_output)
    return io.write_table(out, output, MATCHES)


def summary_table(records: list[str | Path], without_images: dict[str, list[str]] | None = None,
                  matchers: tuple[str, ...] = ("sift", "learned"),
                  estimators: tuple[str, ...] = ("ransac", "magsac")) -> pd.DataFrame:
    """MATCHING_SUMMARY rows from verified_{matcher}_{estimator}.json records (the pair is the
    record's folder name, matcher and estimator come from the file name), plus the extra
    column f_status (F determined "ok" / "degenerate" / "unstable" / "none"; "" for records
    written before it existed). without_images: {pair: its cameras that supply only tracks},
    pairs that were not matched: one row per matcher and estimator with status NO_IMAGES."""
    from webcam3d import io
    from webcam3d.sources import NO_IMAGES, no_images_reason

    rows = []
    for p in map(Path, records):
        rec = io.read_json(p)
        _, matcher, estimator = p.stem.split("_", 2)
        rows.append({"pair": p.parent.name, "matcher": matcher, "estimator": estimator,
                     "tentative": int(rec["n_tentative"]), "verified": int(rec["n_inliers"]),
                     "status": rec["status"], "confidence": float(rec["confidence"]), "reason": rec["reason"],
                     "f_status": rec.get("f_status", "")})
    for pair, cams in sorted((without_images or {}).items()):
        rows += [{"pair": pair, "matcher": m, "estimator": e, "tentative": 0, "verified": 0, "status": NO_IMAGES,
                  "confidence": 0.0, "reason": no_images_reason(cams, "to match"), "f_status": "none"}
                 for m in matchers for e in estimators]
    cols = ["pair", "matcher", "estimator", "tentative", "verified", "status", "confidence", "reason", "f_status"]
    return pd.DataFrame(rows, columns=cols).astype({"tentative": "int64", "verified": "int64", "confidence": float})
