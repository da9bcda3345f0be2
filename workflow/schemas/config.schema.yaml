$schema: "https://json-schema.org/draft/2020-12/schema"
description: webcam3d workflow configuration (config/config.yaml, config/datasets.yaml, --configfile)
type: object
additionalProperties: false
definitions:
  camera:
    type: object
    additionalProperties: false
    properties:
      video: {type: string, description: path of the camera's video file}
      tracks: {type: string, description: "CSV/Parquet/text of frame, x, y[, track_id] instead of a video"}
      fps: {type: number, exclusiveMinimum: 0, description: overrides the container's frame rate}
      width: {type: integer, minimum: 1}
      height: {type: integer, minimum: 1}
      intrinsics:
        type: object
        additionalProperties: false
        description: known intrinsics used as a prior (SIMPLE_DIVISION convention)
        properties:
          f: {type: number, exclusiveMinimum: 0}
          cx: {type: number}
          cy: {type: number}
          k: {type: number}
        required: [f]
      tracking: {type: object, description: per-camera override of the `tracking` section}
  dataset:
    type: object
    additionalProperties: false
    properties:
      twin:
        type: string
        enum: [croatia, newyork, timesq, aalshav, branhot, branpor, rottpor, texair, lauwhav]
        description: generate this synthetic twin instead of reading videos
      seed: {type: integer, description: twin seed (defaults to the global seed)}
      duration: {type: number, exclusiveMinimum: 0, description: twin duration override (s)}
      cameras:
        type: object
        propertyNames: {pattern: "^[A-Za-z0-9-]+$"}
        additionalProperties: {$ref: "#/definitions/camera"}
      control_points: {type: string, description: "CSV point_id, camera, x, y (distorted px)"}
      ground_truth: {type: string, description: folder with cameras.json and objects.parquet}
      reference: {type: string, description: reference camera (default the first by name)}
      pairs:
        type: array
        items: {type: string, pattern: "^[A-Za-z0-9-]+__[A-Za-z0-9-]+$"}
        description: restrict the camera pairs (default all pairs)
      tracking: {type: object, description: per-dataset override of the `tracking` section}
    oneOf:
      - required: [twin]
      - required: [cameras]
        not: {required: [twin]}
properties:
  seed: {type: integer, default: 0}
  twins_dir: {type: string, default: results/twins}
  frames:
    type: object
    additionalProperties: false
    default: {}
    properties:
      n_samples: {type: integer, minimum: 3, default: 60}
      min_frames: {type: integer, minimum: 2, default: 10}
  matching:
    type: object
    additionalProperties: false
    default: {}
    description: per pair tentative matches (webcam3d.matching)
    properties:
      dedup_px: {type: number, minimum: 0, default: 1.5}
      extra_frames: {type: integer, minimum: 0, default: 0, description: sampled video frames matched besides the background}
      sift: &matcher_section
        type: object
        additionalProperties: false
        default: {presets: [sift], resolutions: [null]}
        properties:
          presets:
            type: array
            minItems: 1
            items: {type: string, enum: [sift, sift-plus, aliked+lightglue, disk+lightglue, aliked+lightglue-ms]}
            description: matcher presets (webcam3d.matching.CONFS), their matches pooled
          resolutions:
            type: array
            minItems: 1
            items: {type: [integer, "null"], minimum: 64}
            description: working resolution (long side, px; null = original) per scale, pooled
          sift: {type: object, description: SiftConf overrides (n_features, ratio, contrast_threshold, root_sift, mutual)}
          learned: {type: object, description: LearnedConf overrides (features, aliked_model, max_keypoints, ...)}
      learned:
        <<: *matcher_section
        default: {presets: [aliked+lightglue], resolutions: [1024]}
  verification:
    type: object
    additionalProperties: false
    default: {}
    description: per pair fundamental matrix and reliability (webcam3d.verification)
    properties:
      threshold_px: {type: number, exclusiveMinimum: 0, default: 1.5}
      confidence: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.9999}
      max_iters: {type: integer, minimum: 1, default: 10000}
      min_tentatives: {type: integer, minimum: 8, default: 15}
      seed: {type: integer, default: 0}
      use_calibration: {type: boolean, default: true, description: undistort with calib_single.json when its status is ok}
      draw_max: {type: integer, minimum: 0, default: 300}
      reliability:
        type: object
        additionalProperties: false
        default: {}
        properties:
          min_inliers: {type: integer, minimum: 8, default: 15}
          max_log10_nfa: {type: number, default: -2.0}
          min_hull_fraction: {type: number, minimum: 0, maximum: 1, default: 0.02}
          grid: {type: integer, minimum: 1, default: 8}
          min_grid_cells: {type: integer, minimum: 0, default: 6}
          n_bootstrap: {type: integer, minimum: 0, default: 6}
          bootstrap_fraction: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.7}
          min_stability: {type: number, minimum: 0, maximum: 1, default: 0.6}
  sync:
    type: object
    additionalProperties: false
    default: {}
    properties:
      static_F:
        type: [object, "null"]
        default: {matcher: learned, estimator: magsac}
        description: verified static F to use (results/{ds}/pairs/{a}__{b}/verified_{matcher}_{estimator}.json); null = trajectories only
        additionalProperties: false
        properties: {matcher: {type: string}, estimator: {type: string}}
        required: [matcher, estimator]
      use_calibration: {type: boolean, default: true, description: undistort tracks with calib_single.json when present and ok}
      max_residual_frames: {type: number, exclusiveMinimum: 0, default: 2.0, description: joint solve pair rejection (frames of the faster camera)}
      search_range_s: {type: number, exclusiveMinimum: 0, default: 180.0, description: "offsets searched: |offset| <= this (s)"}
      coarse_step_s: {type: number, exclusiveMinimum: 0, default: 0.2, description: "grid step of the coarse offset search (s)"}
      fine_step_s: {type: number, exclusiveMinimum: 0, default: 0.02, description: "grid step around each peak (s)"}
      sample_hz: {type: number, exclusiveMinimum: 0, default: 10.0, description: "samples per second of camera a's tracks"}
      smooth_s: {type: number, exclusiveMinimum: 0, default: 0.1, description: "time scale of the smoothing splines (s)"}
      max_gap_s: {type: number, exclusiveMinimum: 0, default: 1.0, description: "split tracks at gaps longer than this (s)"}
      min_track_s: {type: number, exclusiveMinimum: 0, default: 1.0, description: "drop track segments shorter than this (s)"}
      inlier_px: {type: number, exclusiveMinimum: 0, default: 3.0, description: "epipolar inlier threshold (Sampson, px) for fine search and refinement"}
      coarse_inlier_px: {type: number, exclusiveMinimum: 0, default: 8.0, description: "threshold on the coarse grid (misalignment up to step/2)"}
      cell_px: {type: number, exclusiveMinimum: 0, default: 10.0, description: "size of the cells counted by the support score (px)"}
      max_points: {type: integer, exclusiveMinimum: 0, default: 600, description: "correspondences per MAGSAC++ run (random subset beyond), fine search"}
      ransac_iters: {type: integer, exclusiveMinimum: 0, default: 400, description: ""}
      coarse_max_points: {type: integer, exclusiveMinimum: 0, default: 250, description: "the same on the coarse grid"}
      coarse_ransac_iters: {type: integer, exclusiveMinimum: 0, default: 150, description: ""}
      n_peaks: {type: integer, exclusiveMinimum: 0, default: 5, description: ""}
      peak_nms_s: {type: number, exclusiveMinimum: 0, default: 1.0, description: "peaks closer than this are one peak"}
      min_peak_ratio: {type: number, exclusiveMinimum: 0, default: 1.3, description: "best peak / second peak (fine scores), else ambiguous"}
      refine_max_samples: {type: integer, exclusiveMinimum: 0, default: 2000, description: "correspondences used per refinement step (even subset)"}
      pair_hyp_multiplicity: {type: number, exclusiveMinimum: 0, default: 2.0, description: "candidates per sample of a above which track-pair H hypotheses replace MAGSAC++"}
      pair_hyp_max: {type: integer, exclusiveMinimum: 0, default: 20, description: "track-pair hypotheses per offset (half on the coarse grid)"}
      coarse_max_samples: {type: integer, exclusiveMinimum: 0, default: 500, description: "samples of a used on the coarse grid (even subset)"}
      fine_max_samples: {type: integer, exclusiveMinimum: 0, default: 2500, description: "samples of a used by the fine search (even subset)"}
      check_static: {type: boolean, default: true, description: "also run the trajectory models when a static F is given, to vet it"}
      static_min_share: {type: number, exclusiveMinimum: 0, default: 0.5, description: "static F support must reach this share of the trajectory model's"}
      models: {type: array, items: {enum: [F, H]}, minItems: 1, default: [F, H], description: "trajectory-only models tried when no static F (H: planar motion)"}
      min_support: {type: integer, exclusiveMinimum: 0, default: 20, description: "distinct cells with inliers at the best offset, else failed"}
      refine_iters: {type: integer, exclusiveMinimum: 0, default: 4, description: ""}
      refine_rate: {type: boolean, default: true, description: "refine the rate (alpha ratio) jointly with the offset"}
      min_pair_inliers: {type: integer, exclusiveMinimum: 0, default: 10, description: "samples for a track pair to be reported as associated"}
      min_pair_ratio: {type: number, exclusiveMinimum: 0, default: 0.8, description: "inlier fraction of a track pair's overlapping samples"}
      pair_median_sigmas: {type: number, exclusiveMinimum: 0, default: 3.0, description: "a pair's median residual must be below this many fit sigmas"}
  datasets:
    type: object
    default: {}
    propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
    additionalProperties: {$ref: "#/definitions/dataset"}
