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
  `min_inlier_ratio` unless k >= `min_inliers_any_ratio` (wrong pairs of real images give a
  minority of chance inliers; correct webcam pairs give far more, or very many);
- stability: re-estimation on `n_bootstrap` random subsets (`bootstrap_fraction` of the
  tentatives) finds the same inlier set (mean Jaccard index >= `min_stability`) and a
  geometry that holds it: the full inlier set lies within `max_bootstrap_sampson_px` (median
  over the subsets of the inliers' median Sampson distance to the subset's F);
- unambiguous parallax: the F inliers off the dominant homography (the parallax inliers: the
  only ones that fix the epipoles, so the ones where a wrong match misleads F) are not mostly
  contested, i.e. accepted by only some of the resampled F's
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

Modules: `estimation` (options, F and the dominant homography), `assessment` (the count,
coverage and resampling checks and the verdict), `degeneracy` (F degeneracy, contested
parallax), `entry` (verify points or a MATCHES table, rule entry, summary table).
"""

from webcam3d.verification.assessment import (
    assess,
    bootstrap_stability,
    coverage,
    epipole_angle_deg,
    epipoles,
    log10_nfa,
)
from webcam3d.verification.degeneracy import contested_parallax, degeneracy
from webcam3d.verification.entry import (
    Verification,
    conf_from_dict,
    intrinsics_from_calib,
    main,
    summary_table,
    usable_F,
    verify_matches,
    verify_points,
)
from webcam3d.verification.estimation import (
    ESTIMATORS,
    ReliabilityConf,
    VerifyConf,
    estimate_fundamental,
    homography_support,
)

__all__ = [
    "ESTIMATORS", "ReliabilityConf", "Verification", "VerifyConf", "assess", "bootstrap_stability",
    "conf_from_dict", "contested_parallax", "coverage", "degeneracy", "epipole_angle_deg", "epipoles",
    "estimate_fundamental", "homography_support", "intrinsics_from_calib", "log10_nfa", "main",
    "summary_table", "usable_F", "verify_matches", "verify_points",
]
