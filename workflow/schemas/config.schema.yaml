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
  recordings:
    type: object
    default: {}
    description: "live streams to record with `snakemake recordings/<name>` (rules/record.smk, webcam3d.record)"
    propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
    additionalProperties:
      type: object
      additionalProperties: false
      required: [url, duration]
      properties:
        url: {type: string, pattern: "^(https?|rtsp|file)://", description: "http(s)://, rtsp:// or file:// URL OpenCV/FFmpeg can open"}
        duration: {type: number, exclusiveMinimum: 0, description: seconds to record}
        segment: {type: number, exclusiveMinimum: 0, default: 300, description: mp4 segment length (s)}
        fps: {type: number, exclusiveMinimum: 0, description: nominal fps written into the mp4 (default the stream's)}
        reconnect_wait: {type: number, minimum: 0, default: 1.0, description: seconds between reconnect attempts}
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
  datasets:
    type: object
    default: {}
    propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
    additionalProperties: {$ref: "#/definitions/dataset"}
