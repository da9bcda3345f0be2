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
- support: the inliers are not a small minority of many tentatives: k / n >=
  `min_inlier_ratio` unless k >= `min_inliers_any_ratio` (wrong pairs of real images give
  10-20 % chance inliers; correct webcam pairs give far more, or very many);
- stability: re-estimation on `n_bootstrap` random subsets (`bootstrap_fraction` of the
  tentatives) finds the same inlier set (mean Jaccard index >= `min_stability`) and a
  geometry that holds it: the full inlier set lies within `max_bootstrap_sampson_px` (median
  over the subsets of the inliers' median Sampson distance to the subset's F);
- unambiguous parallax: the F inliers off the dominant homography (the parallax inliers: the
  only ones that fix the epipoles, and the only ones where wrong matches were found on the
  twins) are not mostly contested, i.e. accepted by only some of the resampled F's
  (bootstrap inlier frequency below `stable_frequency`); a share of contested parallax
  inliers of at least `max_contested_parallax` (with >= `min_parallax_inliers` of them)
  means several F's explain the data about equally well but disagree on which parallax
  matches are right (e.g. features along a horizon that the epipolar lines run along); the
  contested ones are then dropped from the verified matches too. When F is degenerate anyway
  (`max_homography_fraction`: the matches rest on the homography), only the drop applies.

Confirmed inliers: an inlier of the estimator's F is kept as verified only when at least
`min_confirm_frequency` of the resampled F's accept it too (bagging; an F fitted through a
few wrong matches accepts them, F's from subsets without them do not). The estimator's own
count is kept in checks["n_inliers_estimator"].

Degenerate geometry (separate from the status, never discards the matches): `f_status`
says whether F itself is determined, with `f_reason`: "degenerate" when one homography
explains at least `max_homography_fraction` of the F inliers (planar scene, distant scene,
pure rotation, identical views), "unstable" when the epipoles move by more than
`max_bootstrap_epipole_deg` under resampling (median angle between the epipole directions
through a nominal camera with focal = image diagonal; with fewer than
`min_inliers_unstable_f` inliers the pair is also unreliable), "none" without an F, else "ok". The
record also carries the homography `H` (x_b ~ H x_a, same pixels as F),
`homography_fraction` and `zero_parallax` (H is the identity within the threshold:
identical views). The matches stay verified (a planar or distant pair calibrates from H
with two divisions); a consumer of F reads `f_status` before trusting F.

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

from webcam3d.camera import Intrinsics, sampson_distance, transfer_error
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
    min_inlier_ratio: float = 0.25  # inliers / tentatives, unless ...
    min_inliers_any_ratio: int = 150  # ... at least this many inliers
    n_bootstrap: int = 50
    bootstrap_fraction: float = 0.7
    min_stability: float = 0.6  # mean Jaccard of bootstrap inlier sets with the full one
    max_bootstrap_sampson_px: float = 2.0  # inliers' median Sampson to bootstrap F (median over F's)
    max_bootstrap_epipole_deg: float = 25.0  # epipole direction change under resampling (median) ...
    min_inliers_unstable_f: int = 50  # ... flags F "unstable"; with fewer inliers: unreliable
    max_homography_fraction: float = 0.9  # F inliers on one homography: F flagged degenerate
    min_confirm_frequency: float = 0.5  # inliers accepted by fewer of the resampled F's are dropped
    stable_frequency: float = 0.8  # parallax inliers accepted by fewer resampled F's are "contested" ...
    max_contested_parallax: float = 0.5  # ... and this share of them (or more: most) makes the pair unreliable
    min_parallax_inliers: int = 5  # ... when there are at least this many parallax inliers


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
    def f_status(self) -> str:
        """"ok" when F is determined by the inliers, "degenerate" when one homography explains
        them (planar/distant scene, pure rotation, identical views), "unstable" when its
        epipoles move under resampling, "none" when no F was found."""
        return (self.checks.get("degeneracy") or {}).get("f_status", "none")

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


def epipoles(F: Array) -> tuple[Array, Array]:
    """Unit homogeneous epipoles (e_a, e_b) of F: F e_a = 0 (in image a), F^T e_b = 0."""
    _, _, vt = np.linalg.svd(F)
    _, _, ut = np.linalg.svd(F.T)
    return vt[-1], ut[-1]


def epipole_angle_deg(e1: Array, e2: Array, size: tuple[int, int]) -> float:
    """Angle (deg) between the viewing directions of two homogeneous epipoles [3] of an image
    of size (width, height) through a nominal camera (focal = diagonal, centred principal
    point); sign-invariant, finite for epipoles at infinity."""
    w, h = size
    Kinv = np.linalg.inv(np.array([[np.hypot(w, h), 0, w / 2], [0, np.hypot(w, h), h / 2], [0, 0, 1.0]]))
    d1, d2 = Kinv @ e1, Kinv @ e2
    c = abs(float(d1 @ d2)) / (np.linalg.norm(d1) * np.linalg.norm(d2))
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def bootstrap_stability(xa: Array, xb: Array, inliers: Array, conf: VerifyConf, F: Array | None = None,
                        size_a: tuple[int, int] | None = None, size_b: tuple[int, int] | None = None) -> dict:
    """Re-estimate F on `n_bootstrap` random subsets of the tentatives. Returns a dict with
    `stability` (mean Jaccard index between the inlier set and each subset F's inlier set over
    all tentatives), `bootstrap_jaccard` [B], `frequency` [N] (share of the subset F's whose
    inliers, at threshold_px over all tentatives, include each tentative), and when F and the sizes are given
    `bootstrap_sampson_px` (median over subsets of the median Sampson distance (px) of the full
    inlier set to the subset's F) and `bootstrap_epipole_deg` (median over subsets of the larger
    of the two epipole direction changes, see epipole_angle_deg)."""
    r = conf.reliability
    rng = np.random.default_rng(conf.seed)
    n = len(xa)
    m = max(8, int(round(r.bootstrap_fraction * n)))
    jac, samp, epi = [], [], []
    hits = np.zeros(n)
    e_full = epipoles(F) if F is not None else None
    for b in range(r.n_bootstrap):
        sub = rng.choice(n, size=min(n, m), replace=False)
        Fb, _ = estimate_fundamental(xa[sub], xb[sub], VerifyConf(
            estimator=conf.estimator, threshold_px=conf.threshold_px, confidence=conf.confidence,
            max_iters=conf.max_iters, seed=conf.seed + 1 + b))
        if Fb is None:
            jac.append(0.0)
            samp.append(np.inf)
            epi.append(90.0)
            continue
        db = sampson_distance(Fb, xa, xb)
        ib = db < conf.threshold_px
        hits += ib
        union = np.sum(ib | inliers)
        jac.append(float(np.sum(ib & inliers) / union) if union else 0.0)
        samp.append(float(np.median(db[inliers])) if inliers.any() else np.inf)
        if e_full is not None and size_a is not None and size_b is not None:
            ea, eb = epipoles(Fb)
            epi.append(max(epipole_angle_deg(ea, e_full[0], size_a), epipole_angle_deg(eb, e_full[1], size_b)))
    out = {"stability": float(np.mean(jac)) if jac else 0.0, "bootstrap_jaccard": jac,
           "frequency": hits / r.n_bootstrap if r.n_bootstrap else np.ones(n)}  # no resampling: all confirmed
    if F is not None:
        out["bootstrap_sampson_px"] = float(np.median(samp)) if samp else None
        out["bootstrap_epipole_deg"] = float(np.median(epi)) if epi else None
    return out


def homography_support(xa: Array, xb: Array, threshold_px: float, seed: int = 0, max_iters: int = 10000,
                       confidence: float = 0.9999) -> tuple[Array | None, Array]:
    """The dominant homography of correspondences xa, xb [N x 2] (x_b ~ H x_a) by seeded
    MAGSAC++: (H [3 x 3] or None, inlier mask [N] at `threshold_px` transfer error (px, in image b))."""
    n = len(xa)
    if n < 4:
        return None, np.zeros(n, bool)
    cv2.setRNGSeed(seed)
    try:
        H, mask = cv2.findHomography(np.ascontiguousarray(xa, np.float64), np.ascontiguousarray(xb, np.float64),
                                     cv2.USAC_MAGSAC, threshold_px, maxIters=max_iters, confidence=confidence)
    except cv2.error as exc:
        log.debug("findHomography failed: %s", exc)
        return None, np.zeros(n, bool)
    if H is None or mask is None:
        return None, np.zeros(n, bool)
    return H / H[2, 2] if abs(H[2, 2]) > 1e-12 else H, mask.ravel().astype(bool)


def degeneracy(xa: Array, xb: Array, inliers: Array, conf: VerifyConf) -> dict:
    """Is F determined by its inliers? Fits one homography to the inliers (at twice the F
    threshold, to allow for F's one-sided Sampson error) and reports `homography_fraction`
    (inliers it explains / F inliers), `H`, `zero_parallax` (H is the identity within the
    threshold: identical views) and `f_status` "degenerate" / "ok" with `f_reason`."""
    r = conf.reliability
    k = int(inliers.sum())
    if k < 8:
        return {"f_status": "none", "f_reason": f"only {k} inliers: F undetermined", "H": None,
                "homography_fraction": None, "zero_parallax": False}
    ya, yb = xa[inliers], xb[inliers]
    H, hm = homography_support(ya, yb, 2.0 * conf.threshold_px, conf.seed)
    frac = float(hm.mean()) if H is not None else 0.0
    zero = bool(np.median(np.linalg.norm(yb - ya, axis=1)) < conf.threshold_px
                and np.mean(np.linalg.norm(yb - ya, axis=1) < 2.0 * conf.threshold_px) >= r.max_homography_fraction)
    out = {"H": H, "homography_fraction": frac, "zero_parallax": zero, "f_status": "ok", "f_reason": ""}
    if zero:
        out |= {"f_status": "degenerate", "f_reason": "zero parallax: the matched points do not move between the "
                "images (identical views), F undetermined"}
    elif frac >= r.max_homography_fraction:
        out |= {"f_status": "degenerate", "f_reason": f"homography explains {frac * 100:.0f} % of the {k} inliers "
                "(planar or distant scene, or pure rotation): F degenerate"}
    return out


def contested_parallax(xa: Array, xb: Array, inliers: Array, frequency: Array, H: Array | None,
                       conf: VerifyConf) -> dict:
    """Parallax inliers (inliers farther than 2 threshold_px from the homography H [3 x 3],
    x_b ~ H x_a, in image b; all inliers when H is None) and how many of them are contested:
    accepted by fewer than `stable_frequency` of the resampled F's (`frequency` [N] from
    bootstrap_stability). Returns n_parallax, n_contested, contested_share (None without
    parallax inliers) and mask [N] (the contested parallax inliers)."""
    r = conf.reliability
    idx = np.flatnonzero(inliers)
    par = np.ones(len(idx), bool)
    if H is not None and len(idx):
        par = ~(np.linalg.norm(transfer_error(H, xa[idx], xb[idx]), axis=1) < 2.0 * conf.threshold_px)
    n_par = int(par.sum())
    contested = idx[par][frequency[idx[par]] < r.stable_frequency]
    mask = np.zeros(len(inliers), bool)
    mask[contested] = True
    return {"n_parallax": n_par, "n_contested": len(contested), "contested_share": len(contested) / n_par if n_par else None,
            "mask": mask}


def assess(xa: Array, xb: Array, F: Array, inliers: Array, size_a: tuple[int, int], size_b: tuple[int, int],
           conf: VerifyConf) -> tuple[str, str, float, dict, Array]:
    """Reliability of an estimated F: (status, reason, confidence, checks, confirmed inlier
    mask [N]: the inliers that at least `min_confirm_frequency` of the resampled F's accept,
    less the contested parallax inliers when F is ambiguous, see the module docstring).
    The count, coverage and degeneracy checks are on the confirmed inliers; the resampling
    checks compare the estimator's inlier set with the resampled F's."""
    r = conf.reliability
    n, k_est = len(xa), int(inliers.sum())
    boot = bootstrap_stability(xa, xb, inliers, conf, F, size_a, size_b) if k_est >= 8 else \
        {"stability": 0.0, "bootstrap_jaccard": [], "bootstrap_sampson_px": None, "bootstrap_epipole_deg": None,
         "frequency": np.zeros(n)}
    freq = boot.pop("frequency")
    confirmed = inliers & (freq >= r.min_confirm_frequency) if k_est >= 8 else inliers.copy()
    # parallax inliers (off the dominant homography of the confirmed inliers) that only some
    # resampled F's accept; when they are a large share, F is ambiguous and they are not verified
    deg0 = degeneracy(xa, xb, confirmed, conf)
    con = contested_parallax(xa, xb, confirmed, freq, deg0["H"], conf)
    ambiguous = (con["n_parallax"] >= r.min_parallax_inliers and con["contested_share"] is not None
                 and con["contested_share"] >= r.max_contested_parallax)
    contested = con.pop("mask")
    if ambiguous:  # the contested parallax matches are not verified
        confirmed &= ~contested
    # a degenerate F (one homography explains the inliers) has a poorly determined parallax part
    # by definition: its matches rest on the homography, so ambiguity only drops the contested ones
    ambiguous_f = ambiguous and deg0["f_status"] == "ok"
    con["n_contested_dropped"] = int(contested.sum()) if ambiguous else 0
    k = int(confirmed.sum())
    nfa = max(log10_nfa(n, k, conf.threshold_px, size_a), log10_nfa(n, k, conf.threshold_px, size_b))
    hull_a, cells_a = coverage(xa[confirmed], size_a, r.grid)
    hull_b, cells_b = coverage(xb[confirmed], size_b, r.grid)
    stab = boot["stability"]
    res = sampson_distance(F, xa[confirmed], xb[confirmed]) if k else np.zeros(0)
    checks = {
        "n_tentative": n, "n_inliers": k, "n_inliers_estimator": k_est, "inlier_ratio": k / n if n else 0.0,
        "log10_nfa": nfa,
        "hull_fraction_a": hull_a, "hull_fraction_b": hull_b, "grid_cells_a": cells_a, "grid_cells_b": cells_b,
        **boot, **con,
        "median_sampson_px": float(np.median(res)) if k else None,
    }
    problems = []
    if k < r.min_inliers:
        problems.append(f"only {k} inliers (< {r.min_inliers})")
    if not nfa <= r.max_log10_nfa:
        problems.append(f"{k} inliers of {n} tentatives could be chance (log10 NFA {nfa:.1f} > {r.max_log10_nfa})")
    if n and k / n < r.min_inlier_ratio and k < r.min_inliers_any_ratio:
        problems.append(f"{k} inliers are only {k / n * 100:.0f} % of {n} tentatives (< {r.min_inlier_ratio * 100:.0f} % "
                        f"with fewer than {r.min_inliers_any_ratio} inliers)")
    if min(hull_a, hull_b) < r.min_hull_fraction or min(cells_a, cells_b) < r.min_grid_cells:
        problems.append(f"inliers clustered (hull {hull_a:.3f}/{hull_b:.3f} of the images, "
                        f"{cells_a}/{cells_b} of {r.grid * r.grid} grid cells)")
    if stab < r.min_stability:
        problems.append(f"unstable under resampling (mean Jaccard {stab:.2f} < {r.min_stability})")
    bs, be = boot.get("bootstrap_sampson_px"), boot.get("bootstrap_epipole_deg")
    if k_est >= 8 and (bs is None or not bs <= r.max_bootstrap_sampson_px):
        problems.append(f"F unstable under resampling (inliers' median Sampson {bs:.1f} px to resampled F > "
                        f"{r.max_bootstrap_sampson_px} px)")
    if ambiguous_f:
        problems.append(f"F ambiguous: {con['n_contested']} of the {con['n_parallax']} inliers off the dominant "
                        f"homography are accepted by fewer than {r.stable_frequency * 100:.0f} % of the resampled F's "
                        f"({con['contested_share'] * 100:.0f} % >= {r.max_contested_parallax * 100:.0f} %; dropped)")
    deg = degeneracy(xa, xb, confirmed, conf) if con["n_contested_dropped"] else deg0
    if k >= 8 and deg["f_status"] == "ok" and (be is None or not be <= r.max_bootstrap_epipole_deg):
        # F poorly determined (narrow view, nearly planar or distant scene): a flag on F, not on
        # the matches (correct matches of such pairs keep 99-100 % precision on the twins)
        deg |= {"f_status": "unstable", "f_reason": f"epipoles move {be:.0f} deg under resampling "
                f"(> {r.max_bootstrap_epipole_deg:.0f} deg): F poorly determined"}
        if k < r.min_inliers_unstable_f:  # few inliers and no stable geometry: not supported
            problems.append(f"epipoles unstable under resampling ({be:.0f} deg) with only {k} inliers "
                            f"(< {r.min_inliers_unstable_f})")
    checks |= {key: deg[key] for key in ("f_status", "homography_fraction", "zero_parallax")}
    # confidence: product of soft scores of each check, each 1 when comfortably passed
    c_count = 1.0 / (1.0 + 10.0 ** ((nfa - r.max_log10_nfa) / 4.0)) if np.isfinite(nfa) else 0.0
    c_cov = (min(1.0, min(hull_a, hull_b) / max(2 * r.min_hull_fraction, 1e-12))
             * min(1.0, min(cells_a, cells_b) / max(2 * r.min_grid_cells, 1e-12)))
    confidence = float(np.clip(c_count * c_cov * stab, 0.0, 1.0))
    checks["degeneracy"] = deg
    note = f"; {deg['f_reason']}" if deg["f_status"] != "ok" else ""
    if problems:
        return "unreliable", "; ".join(problems) + note, confidence, checks, confirmed
    return "ok", (f"{k} inliers ({k_est - k} of the estimator's unconfirmed), log10 NFA {nfa:.0f}, hull "
                  f"{min(hull_a, hull_b):.2f}, stability {stab:.2f}, resampled F {bs:.2f} px / {be:.1f} deg, "
                  f"{con['n_contested']}/{con['n_parallax']} parallax inliers contested"
                  f"{' (dropped)' if con['n_contested_dropped'] else ''}{note}"), confidence, checks, confirmed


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
        # added in session 3 (F degeneracy; status/F above keep their meaning): consumers of F
        # check f_status; H is in the same pixels (frame) as F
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
    log.info("%s %s: %s (%s), %d of %d verified, confidence %.2f, F %s, %.1f s", matches, estimator, rec["status"],
             rec["reason"], rec["n_inliers"], rec["n_tentative"], rec["confidence"], rec["f_status"], rec["seconds"])
    if figure_output:
        title = f"{estimator}: {rec['n_inliers']}/{rec['n_tentative']} {rec['status']} conf {rec['confidence']:.2f}"
        title += f", F {rec['f_status']}" if rec["f_status"] != "ok" else ""
        io.write_image(draw_matches(img_a, img_b, out, max_lines=int((conf or {}).get("draw_max", 300)),
                                    title=title), figure_output)
    io.write_json(rec, record_output)
    return io.write_table(out, output, MATCHES)


def summary_table(records: list[str | Path]) -> pd.DataFrame:
    """MATCHING_SUMMARY rows from verified_{matcher}_{estimator}.json records (the pair is the
    record's folder name, matcher and estimator come from the file name), plus the extra
    column f_status (F determined "ok" / "degenerate" / "unstable" / "none"; "" for records
    written before it existed)."""
    from webcam3d import io

    rows = []
    for p in map(Path, records):
        rec = io.read_json(p)
        _, matcher, estimator = p.stem.split("_", 2)
        rows.append({"pair": p.parent.name, "matcher": matcher, "estimator": estimator,
                     "tentative": int(rec["n_tentative"]), "verified": int(rec["n_inliers"]),
                     "status": rec["status"], "confidence": float(rec["confidence"]), "reason": rec["reason"],
                     "f_status": rec.get("f_status", "")})
    cols = ["pair", "matcher", "estimator", "tentative", "verified", "status", "confidence", "reason", "f_status"]
    return pd.DataFrame(rows, columns=cols).astype({"tentative": "int64", "verified": "int64", "confidence": float})
