"""Synchronise cameras from object trajectories (time offset and frame-rate ratio per pair).

Method (after Albl et al. 2017 / Li et al. 2020, extended to many objects, automatic
cross-camera track association and sub-frame accuracy):

1. Each 2D track is split at gaps and fitted with a smoothing spline x(tau), y(tau) on the
   camera's own nominal clock tau = frame / fps (seconds) (samples).
2. Clock model of a pair: tau_b = rate * tau_a + offset (rate ~ 1 from the nominal fps).
   Tracks of a are sampled at fixed times; every (sample, track of b) that exists at the mapped
   time is a tentative correspondence. For each offset of a coarse grid covering the whole
   search range, the epipolar consistency of these correspondences is scored (scoring): with the
   static fundamental matrix when a reliable one is given (vectorised over all offsets), otherwise
   with an F estimated by MAGSAC++ from the pooled trajectory correspondences themselves. When the
   static scene is planar or distant (one homography H explains the static matches, so F is
   ill-conditioned), the plane + parallax model F = [e_b]_x H leaves only the 2-dof epipole free
   (parallax): chance correspondences between different objects, which a free 7-dof F fits at
   every offset, do not fit it. The score is the number of distinct image cells (in both views)
   covered by inliers, which is immune to a hovering or stopped object piling up inliers. The
   result is a score curve over the offset.
3. The best peaks of the curve are searched again on a fine grid (search); the best must beat the
   second by `min_peak_ratio` (an obvious peak), else the pair fails as ambiguous. An ambiguous
   pair still refines its best peak and keeps it as `candidate` (status "unreliable") beside its
   unchanged failed record: with more than two cameras, solve_cameras uses a candidate edge only
   when it closes a triangle of pairs within cycle_tol_frames (cameras.check_candidates).
4. rate, offset (and F when it is not given) are refined jointly by robust least squares on the
   spline-interpolated correspondences (continuous, sub-frame; refinement), alternating with
   re-association of each sample of a to its best track of b, then once more on the associated
   track pairs only (record). Uncertainty from the Gauss-Newton covariance. A rate within
   rate_hold_z sigmas of the nominal fps ratio is held at nominal (its noise would tilt the
   mapping away from the overlap).
5. Track pairs whose correspondences are mostly epipolar inliers are reported as associated, when
   their median residual is within the bound of the model's residual kind (associate).
Without a good static F or plane + parallax peak, the trajectory models are searched H first
(model_order); a good H peak ends the search (stop_at_good_model). pair.sync_pair runs one pair,
cameras.solve_cameras joins the pairs, entry has the rules' file-level entries.

Conventions: pair mapping frame_b = a * frame_a + b (a = rate * fps_b / fps_a, b = offset * fps_b);
in DESIGN.md form with camera a as reference: alpha_a = 1 / fps_a, beta_a = 0,
alpha_b = 1 / (a fps_a), beta_b = -b / (a fps_a) (frame j of camera i at t = alpha_i j + beta_i).
All pixel coordinates are distorted pixels of the track tables unless an `undistort` callable
is given per camera, in which case the given F applies to the undistorted pixels.
"""

from webcam3d.sync.associate import pair_median_max, reported_pairs, track_pairs  # noqa: F401
from webcam3d.sync.cameras import check_candidates, invert_pair, solve_cameras  # noqa: F401
from webcam3d.sync.conf import SyncConf  # noqa: F401
from webcam3d.sync.entry import PairResult, main_dataset, main_pair  # noqa: F401
from webcam3d.sync.inputs import PairInputs, static_homography, two_view_undistortion  # noqa: F401
from webcam3d.sync.motion import epipolar_motion  # noqa: F401
from webcam3d.sync.pair import model_order, sync_pair  # noqa: F401
from webcam3d.sync.parallax import parallax_F, score_offsets_parallax  # noqa: F401
from webcam3d.sync.refinement import refine  # noqa: F401
from webcam3d.sync.samples import (  # noqa: F401
    Samples,
    Segment,
    correspondences,
    fit_segments,
    sample_segments,
    subsample,
)
from webcam3d.sync.scoring import model_distance, score_offsets  # noqa: F401
