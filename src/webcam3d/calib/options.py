"""Options of the single-view and two-view calibration."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TwoViewConf:
    """Options of `calibrate_two_view` (defaults in config/config.yaml, section calibration)."""

    threshold_px: float = 2.0  # inlier threshold on the distorted Sampson error (pixels)
    max_iters: int = 20000  # RANSAC samples at most
    confidence: float = 0.999
    lo_samples: int = 30  # local optimisation: inner 12-point samples from the inliers
    min_inliers: int = 30
    min_coverage: float = 0.05  # inliers' convex hull / image area, per camera
    lam_min: float = -0.7  # bounds of lam (dimensionless, scaled coordinates)
    lam_max: float = 1.0
    max_rel_focal_std: float = 0.15  # focal 1-sigma / focal above this -> unreliable
    min_axes_distance: float = 0.02  # principal-point epipolar distance (scaled units)
    max_homography_fraction: float = 0.85  # inliers explained by one homography -> unreliable
    max_anchor_residual: float = 0.05  # singular-value gap of E with a known focal (anchored mode)
    pp_radius_frac: float = 0.01  # plausible principal-point error (fraction of the long side)
    max_pp_sensitivity: float = 0.10  # focal change when the principal points move that much -> unreliable
    homography_distortion: bool = True  # dominant homography: distortions from it (see refine_homography_distortion)
    homography_fit_px: float = 2.0  # ... fitted on the matches within this (px) of the homography (0: within 2 x threshold_px)
    n_bootstrap: int = 40  # inlier resamples for the focal's stability (0: off)
    max_distortion_disagreement: float = 0.02  # vs a single-view lam: corner displacement / long side -> unreliable
    max_bootstrap_spread: float = 0.10  # half 16-84 % range of bootstrap focals / focal -> unreliable
    line_distortion_max_cost_increase: float = 0.25  # a camera's line-based (single-view) distortion is adopted when
    # holding it raises the pair's robust Sampson cost by less than this (relative); 0: never
    seed: int = 0


@dataclass(frozen=True)
class SingleViewConf:
    """Options of `calibrate_single_view` (defaults in config/config.yaml, section calibration)."""

    blur_sigma: float = 1.0  # Gaussian blur (px) of the gradient the segment points are moved to
    segment_min_px: float = 10.0  # shorter LSD segments are dropped (scaled with image size / 1000)
    trim_px: float = 2.0  # points dropped at both ends of each segment
    link_gap_frac: float = 0.012  # segments whose ends are this close (fraction of the long side) may continue each other
    link_turn_deg: float = 12.0  # ... when their directions turn by at most this
    min_arc_px: float = 40.0  # arcs with fewer edge points are dropped (scaled with image size / 1000)
    max_arc_rms_px: float = 0.8  # arc must be a clean circle in the distorted image
    max_arc_points: int = 64  # the distortion search scores each arc on at most this many of its points
    line_rms_px: float = 1.0  # arc counts as straightened when its rms residual is below this
    lam_min: float = -0.7
    lam_max: float = 0.5
    lam_grid: int = 121
    min_arcs: int = 8
    vp_angle_deg: float = 1.5  # line-to-vanishing-point consistency
    vp_lam_window: float = 0.08  # lam refined by straightness and convergence within this of the straightness estimate (0: off)
    vp_hypotheses: int = 600
    vp_max: int = 5
    vp_min_lines: int = 5
    ortho_tol_deg: float = 4.0  # third VP must be this close to orthogonal to the other two
    f_min_scaled: float = 0.25  # plausible focal range in units of s (FOV about 150 .. 19 deg)
    f_max_scaled: float = 6.0
    max_rel_focal_std: float = 0.04  # focal 1-sigma (VPs and principal point) / focal above this -> unreliable
    pp_radius_frac: float = 0.01  # plausible principal-point error (fraction of the long side, as two_view), part of the 1-sigma
    max_triplet_sigma: float = 2.5  # orthogonal triplet: pairwise focals further apart (in 1-sigma, ~99 %) -> unreliable
    rival_score_ratio: float = 0.5  # another orthogonal pair whose focal disagrees (as above, and beyond max_rel_focal_std) scoring this much of the chosen one's -> unreliable
    seed: int = 0
