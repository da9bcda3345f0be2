# webcam3d defaults. Every key is documented and validated in workflow/schemas/config.schema.yaml.
# Datasets live in config/datasets.yaml; add your own with `--configfile my.yaml`.

seed: 0                      # seeds every random choice (twins, RANSAC, sampling)
twins_dir: results/twins     # where synthetic twins are generated

frames:
  n_samples: 60              # frames sampled evenly over each video (background, matching)
  min_frames: 10             # a video with fewer frames is rejected with a clear error
