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
  datasets:
    type: object
    default: {}
    propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
    additionalProperties: {$ref: "#/definitions/dataset"}
