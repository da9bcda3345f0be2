# webcam3d defaults. Every key is documented and validated in workflow/schemas/config.schema.yaml.
# Datasets live in config/datasets.yaml; add your own with `--configfile my.yaml`.

seed: 0                      # seeds every random choice (twins, RANSAC, sampling)
twins_dir: results/twins     # where synthetic twins are generated

frames:
  n_samples: 60              # frames sampled evenly over each video (background, matching)
  min_frames: 10             # a video with fewer frames is rejected with a clear error

calibration:
  matcher: learned           # verified matches that feed two-view calibration: matcher ...
  estimator: magsac          # ... and estimator (falls back to the tentative matches when not ok)
  two_view:                  # webcam3d.calib.two_view.TwoViewConf (all keys optional)
    threshold_px: 2.0        # inlier threshold, distorted Sampson error (px)
    min_inliers: 30
    min_coverage: 0.05       # inliers' convex hull / image area below this -> unreliable
    max_rel_focal_std: 0.15  # focal 1-sigma / focal above this -> unreliable (degenerate geometry)
  single:                    # webcam3d.calib.single_view.SingleViewConf (all keys optional)
    line_rms_px: 1.0         # an arc is straight when its rms residual is below this (px)
    vp_angle_deg: 1.5        # line to vanishing point consistency (degrees)
    max_rel_focal_std: 0.05  # focal 1-sigma / focal above this -> unreliable
