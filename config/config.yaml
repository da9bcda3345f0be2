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
