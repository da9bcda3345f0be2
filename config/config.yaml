# webcam3d defaults. Every key is documented and validated in workflow/schemas/config.schema.yaml.
# Datasets live in config/datasets.yaml; add your own with `--configfile my.yaml`.

seed: 0                      # seeds every random choice (twins, RANSAC, sampling)
twins_dir: results/twins     # where synthetic twins are generated

frames:
  n_samples: 60              # frames sampled evenly over each video (background, matching)
  min_frames: 10             # a video with fewer frames is rejected with a clear error

matching:                    # per pair tentative matches (rules/matching.smk, webcam3d.matching)
  dedup_px: 1.5              # pooled matches closer than this in both images count once
  extra_frames: 0            # also match this many sampled video frames per pair (pooled)
  sift:                      # the `sift` matcher: presets pooled, see webcam3d.matching.CONFS
    presets: [sift]
    resolutions: [null]      # long image side per scale (null = original size), pooled
  learned:                   # the `learned` matcher (ALIKED+LightGlue default, weights offline)
    presets: [aliked+lightglue]
    resolutions: [1024]

verification:                # per pair F + reliability (webcam3d.verification)
  threshold_px: 1.5          # RANSAC inlier threshold / MAGSAC++ max sigma, original pixels
  confidence: 0.9999
  max_iters: 10000
  min_tentatives: 15         # fewer tentative matches: status failed (no overlap)
  seed: 0
  use_calibration: true      # undistort with calib_single.json when present and status ok
  draw_max: 300              # matches drawn in the PNG
  reliability:
    min_inliers: 15
    max_log10_nfa: -2.0      # a-contrario: expected false alarms of the inlier count
    min_hull_fraction: 0.02  # robust convex hull of inliers / image area, each image
    grid: 8
    min_grid_cells: 6        # grid cells holding >= 2 inliers, each image
    n_bootstrap: 6
    bootstrap_fraction: 0.7
    min_stability: 0.6       # mean Jaccard of bootstrap inlier sets

reconstruction:              # per dataset and variant: GTSAM factor graph (rules/reconstruction.smk, webcam3d.recon)
  variants: [single-ransac-SO, single-ransac-DO, single-ransac-SD_un, single-ransac-SD_sc,
             single-magsac-SO, single-magsac-DO, single-magsac-SD_un, single-magsac-SD_sc,
             two-ransac-SO, two-ransac-DO, two-ransac-SD_un, two-ransac-SD_sc,
             two-magsac-SO, two-magsac-DO, two-magsac-SD_un, two-magsac-SD_sc]
  matchers: [sift, learned]  # verified matches of these matchers are chained into static tracks
  knot_spacing_s: 0.5        # cubic B-spline knot spacing of trajectories (s, reference clock)
  gap_split_s: 3.0           # a trajectory unseen by two cameras this long is split into pieces
  interp_max_gap_s: 0.25     # 2D tracks are interpolated only across gaps this short
  motion_sigma_rel: 0.02     # sigma of control-point second differences / mean camera-scene distance
  init_thr_px: 2.0           # essential-matrix / PnP inlier threshold
  outlier_px: 4.0            # observations above this reprojection error after BA are rejected
  min_init_corr: 15          # fewest correspondences of an initial pair
  min_register: 12           # fewest PnP inliers to register a camera
  ba_rounds: 3               # final BA + outlier rejection rounds
  max_iterations: 60         # Gauss-Newton iterations per BA
  rel_tol: 1.0e-4            # final BA stops when the error falls by less than this fraction
  ctrl_per_factor: 24        # spline knot spans per spline-reprojection factor (vectorisation grain)
  sigma_px: 1.0              # observation noise
  loss: huber                # robust loss per observation: huber, cauchy, none
  loss_scale: 2.0            # robust loss scale (in sigmas)
  f_prior_rel: 0.2           # focal prior sigma, fraction of the initial focal
  k_prior: 0.2               # distortion prior sigma (division k, focal-normalised)
  pp_prior_px: 0.0           # principal point prior sigma (px); 0 = held at the image centre
