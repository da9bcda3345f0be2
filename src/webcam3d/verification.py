"""Robust two-view verification: a fundamental matrix with RANSAC or MAGSAC++ and an
assessment of whether the verified geometry is supported at all.

Coordinates: tentative matches come in distorted pixels (MATCHES table). With a calibration
estimate (`Intrinsics` per camera) they are undistorted to pinhole pixels of the same f, cx,
cy before estimation and F is in those undistorted pixels (`frame = "undistorted"`); without,
F is on the raw pixels (`frame = "distorted"`). x_b^T F x_a = 0 in homogeneous pixels.

Reliability (status "ok" / "unreliable" / "failed" with a reason, plus a confidence in
[0, 1]); a pair is "ok" only when all of these hold:
- count: the inliers are too many to be chance. A-contrario test (Moisan & Stival 2004,
  ORSA): log10 NFA = log10(n - 7) + log10 C(n, k) + log10 C(k, 7) + (k - 7) log10 p with p =
  2 t D / A the probability that a random point falls within t px of a random epipolar line
  of an image with diagonal D and area A; requires log10 NFA <= `max_log10_nfa`, and
  k >= `min_inliers`;
- coverage: the inliers span a convex hull of at least `min_hull_fraction` of each image and
  occupy at least `min_grid_cells` cells (>= 2 inliers each) of a `grid` x `grid` partition
  in each image (`coverage`, robust to a few stray inliers);
- stability: re-estimation on `n_bootstrap` random subsets (`bootstrap_fraction` of the
  tentatives) finds the same inlier set: mean Jaccard index >= `min_stability`.
"failed" means no geometry could be estimated (too few tentatives, estimator returned
nothing); the result is then valid and empty.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from scipy.spatial import ConvexHull, QhullError
from scipy.special import gammaln

from webcam3d.camera import Intrinsics, sampson_distance
from webcam3d.matching import empty_matches, matches_array

log = logging.getLogger(__name__)
Array = np.ndarray

ESTIMATORS = {"ransac": cv2.FM_RANSAC, "magsac": cv2.USAC_MAGSAC}


@dataclass(frozen=True, kw_only=True)
class ReliabilityConf:
    min_inliers: int = 15
    max_log10_nfa: float = -2.0  # expected false alarms <= 0.01
    min_hull_fraction: float = 0.02  # convex hull of the inliers / image area, each image
    grid: int = 8
    min_grid_cells: int = 4  # occupied cells of the grid x grid partition, each image
    n_bootstrap: int = 6
    bootstrap_fraction: float = 0.7
    min_stability: float = 0.6  # mean Jaccard of bootstrap inlier sets with the full one


@dataclass(frozen=True, kw_only=True)
class VerifyConf:
    """estimator: "ransac" (cv2.FM_RANSAC) or "magsac" (cv2.USAC_MAGSAC, MAGSAC++).
    threshold_px: inlier threshold (RANSAC) / maximum sigma bound (MAGSAC++) in pixels of the
    original images; confidence, max_iters: stopping criteria; seed: OpenCV RNG seed."""

    estimator: str = "magsac"
    threshold_px: float = 1.5
    confidence: float = 0.9999
    max_iters: int = 10000
    min_tentatives: int = 15
    seed: int = 0
    reliability: ReliabilityConf = field(default_factory=ReliabilityConf)

    def __post_init__(self) -> None:
        if self.estimator not in ESTIMATORS:
            raise ValueError(f"VerifyConf.estimator must be one of {sorted(ESTIMATORS)}, got {self.estimator!r}")
        if self.threshold_px <= 0:
            raise ValueError(f"VerifyConf.threshold_px must be > 0, got {self.threshold_px}")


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
    def n_inliers(self) -> int:
        return int(self.inliers.sum())


# ---------------------------------------------------------------- estimation
def estimate_fundamental(xa: Array, xb: Array, conf: VerifyConf) -> tuple[Array | None, Array]:
    """Robust F (x_b^T F x_a = 0) from point arrays [N x 2]; returns (F or None, mask [N] bool)."""
    n = len(xa)
    if n < 8:
        return None, np.zeros(n, bool)
    cv2.setRNGSeed(conf.seed)
    try:
        F, mask = cv2.findFundamentalMat(np.ascontiguousarray(xa, np.float64), np.ascontiguousarray(xb, np.float64),
                                         ESTIMATORS[conf.estimator], conf.threshold_px, conf.confidence,
                                         conf.max_iters)
    except cv2.error as exc:  # degenerate input (e.g. all points identical)
        log.debug("findFundamentalMat failed: %s", exc)
        return None, np.zeros(n, bool)
    if F is None or F.shape != (3, 3) or mask is None:
        return None, np.zeros(n, bool)
    return F / np.linalg.norm(F), mask.ravel().astype(bool)


# ---------------------------------------------------------------- reliability checks
def log10_nfa(n: int, k: int, threshold_px: float, size: tuple[int, int]) -> float:
    """A-contrario log10 number of false alarms for k of n matches agreeing with an F
    (7-point minimal sample) at threshold_px in an image of size (width, height)."""
    if k <= 7 or n <= 7:
        return float("inf")
    w, h = size
    p = min(1.0, 2.0 * threshold_px * np.hypot(w, h) / (w * h))
    lc = lambda a, b: (gammaln(a + 1) - gammaln(b + 1) - gammaln(a - b + 1)) / np.log(10)  # noqa: E731
    return float(np.log10(n - 7) + lc(n, k) + lc(k, 7) + (k - 7) * np.log10(p))


def coverage(x: Array, size: tuple[int, int], grid: int = 8, trim: float = 0.1) -> tuple[float, int]:
    """Robust spread of points x [N x 2] in an image of size (width, height): (area of the
    convex hull of the points left after dropping the `trim` fraction farthest from their
    median, as a fraction of the image area; number of cells of a grid x grid partition
    holding at least 2 points). Both ignore a few stray inliers around a tight cluster."""
    w, h = size
    if len(x) == 0:
        return 0.0, 0
    ij = np.floor(np.clip(x / [w, h], 0, 1 - 1e-9) * grid).astype(int)
    _, counts = np.unique(ij, axis=0, return_counts=True)
    cells = int(np.sum(counts >= 2))
    d = np.linalg.norm(x - np.median(x, axis=0), axis=1)
    keep = x[d <= np.quantile(d, 1.0 - trim)] if len(x) >= 10 else x
    if len(keep) < 3:
        return 0.0, cells
    try:
        area = ConvexHull(keep).volume  # 2D: volume is the area
    except QhullError:  # collinear
        area = 0.0
    return float(min(1.0, area / (w * h))), cells


def bootstrap_stability(xa: Array, xb: Array, inliers: Array, conf: VerifyConf) -> tuple[float, list[float]]:
    """Mean Jaccard index between the inlier set and the inlier sets (over all tentatives)
    of F re-estimated on random subsets of the tentatives."""
    r = conf.reliability
    rng = np.random.default_rng(conf.seed)
    n = len(xa)
    m = max(8, int(round(r.bootstrap_fraction * n)))
    jac = []
    for b in range(r.n_bootstrap):
        sub = rng.choice(n, size=min(n, m), replace=False)
        Fb, _ = estimate_fundamental(xa[sub], xb[sub], VerifyConf(
            estimator=conf.estimator, threshold_px=conf.threshold_px, confidence=conf.confidence,
            max_iters=conf.max_iters, seed=conf.seed + 1 + b))
        if Fb is None:
            jac.append(0.0)
            continue
        ib = sampson_distance(Fb, xa, xb) < conf.threshold_px
        union = np.sum(ib | inliers)
        jac.append(float(np.sum(ib & inliers) / union) if union else 0.0)
    return (float(np.mean(jac)) if jac else 0.0), jac


def assess(xa: Array, xb: Array, F: Array, inliers: Array, size_a: tuple[int, int], size_b: tuple[int, int],
           conf: VerifyConf) -> tuple[str, str, float, dict]:
    """Reliability of an estimated F: (status, reason, confidence, checks)."""
    r = conf.reliability
    n, k = len(xa), int(inliers.sum())
    nfa = max(log10_nfa(n, k, conf.threshold_px, size_a), log10_nfa(n, k, conf.threshold_px, size_b))
    hull_a, cells_a = coverage(xa[inliers], size_a, r.grid)
    hull_b, cells_b = coverage(xb[inliers], size_b, r.grid)
    stab, jac = bootstrap_stability(xa, xb, inliers, conf) if k >= 8 else (0.0, [])
    res = sampson_distance(F, xa[inliers], xb[inliers]) if k else np.zeros(0)
    checks = {
        "n_tentative": n, "n_inliers": k, "inlier_ratio": k / n if n else 0.0, "log10_nfa": nfa,
        "hull_fraction_a": hull_a, "hull_fraction_b": hull_b, "grid_cells_a": cells_a, "grid_cells_b": cells_b,
        "stability": stab, "bootstrap_jaccard": jac,
        "median_sampson_px": float(np.median(res)) if k else None,
    }
    problems = []
    if k < r.min_inliers:
        problems.append(f"only {k} inliers (< {r.min_inliers})")
    if not nfa <= r.max_log10_nfa:
        problems.append(f"{k} inliers of {n} tentatives could be chance (log10 NFA {nfa:.1f} > {r.max_log10_nfa})")
    if min(hull_a, hull_b) < r.min_hull_fraction or min(cells_a, cells_b) < r.min_grid_cells:
        problems.append(f"inliers clustered (hull {hull_a:.3f}/{hull_b:.3f} of the images, "
                        f"{cells_a}/{cells_b} of {r.grid * r.grid} grid cells)")
    if stab < r.min_stability:
        problems.append(f"unstable under resampling (mean Jaccard {stab:.2f} < {r.min_stability})")
    # confidence: product of soft scores of each check, each 1 when comfortably passed
    c_count = 1.0 / (1.0 + 10.0 ** ((nfa - r.max_log10_nfa) / 4.0)) if np.isfinite(nfa) else 0.0
    c_cov = min(1.0, min(hull_a, hull_b) / (2 * r.min_hull_fraction)) * min(1.0, min(cells_a, cells_b) / (2 * r.min_grid_cells))
    confidence = float(np.clip(c_count * c_cov * stab, 0.0, 1.0))
    if problems:
        return "unreliable", "; ".join(problems), confidence, checks
    return "ok", f"{k} inliers, log10 NFA {nfa:.0f}, hull {min(hull_a, hull_b):.2f}, stability {stab:.2f}", confidence, checks


# ---------------------------------------------------------------- entry points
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
    inliers = np.zeros(n, bool)
    inliers[np.flatnonzero(ok)] = mask_ok
    status, reason, confidence, checks = assess(xa[ok], xb[ok], F, mask_ok, size_a, size_b, conf)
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
        "checks": v.checks,
        "seconds": v.seconds,
    }
    return out, record


# ---------------------------------------------------------------- workflow entry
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
    log.info("%s %s: %s (%s), %d of %d verified, confidence %.2f, %.1f s", matches, estimator, rec["status"],
             rec["reason"], rec["n_inliers"], rec["n_tentative"], rec["confidence"], rec["seconds"])
    if figure_output:
        title = f"{estimator}: {rec['n_inliers']}/{rec['n_tentative']} {rec['status']} conf {rec['confidence']:.2f}"
        io.write_image(draw_matches(img_a, img_b, out, max_lines=int((conf or {}).get("draw_max", 300)),
                                    title=title), figure_output)
    io.write_json(rec, record_output)
    return io.write_table(out, output, MATCHES)


def summary_table(records: list[str | Path]) -> pd.DataFrame:
    """MATCHING_SUMMARY rows from verified_{matcher}_{estimator}.json records (the pair is the
    record's folder name, matcher and estimator come from the file name)."""
    from webcam3d import io

    rows = []
    for p in map(Path, records):
        rec = io.read_json(p)
        _, matcher, estimator = p.stem.split("_", 2)
        rows.append({"pair": p.parent.name, "matcher": matcher, "estimator": estimator,
                     "tentative": int(rec["n_tentative"]), "verified": int(rec["n_inliers"]),
                     "status": rec["status"], "confidence": float(rec["confidence"]), "reason": rec["reason"]})
    cols = ["pair", "matcher", "estimator", "tentative", "verified", "status", "confidence", "reason"]
    return pd.DataFrame(rows, columns=cols).astype({"tentative": "int64", "verified": "int64", "confidence": float})
