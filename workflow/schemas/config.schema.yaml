$schema: "https://json-schema.org/draft/2020-12/schema"
description: webcam3d workflow configuration (config/config.yaml, config/datasets.yaml, --configfile)
type: object
additionalProperties: false
definitions:
  tracking:
    type: object
    additionalProperties: false
    description: tracker settings (webcam3d.tracking.TrackerConf; unset keys take the preset's values)
    properties:
      preset: {type: string, enum: [mog2, knn, gauss, csrt], description: "named preset (webcam3d.tracking.CONFS)"}
      scene: {type: string, pattern: "^[A-Za-z0-9_-]+$", description: "preset of `scenes.tracking` for this kind of scene: its settings apply at this level (global, dataset or camera) except the keys this section sets itself"}
      method: {type: string, enum: [mog2, knn, gauss, csrt], description: "Detector/tracker: mog2, knn or gauss (background subtraction: MOG2, KNN or one running Gaussian per pixel, then Kalman/Hungarian) or csrt."}
      scale: {type: number, exclusiveMinimum: 0, maximum: 1, description: "Background subtraction runs on frames resized by this factor (speed; centres are refined at full resolution when `refine` is set)."}
      downscale: {type: string, enum: [area, linear, nearest], description: "Interpolation of the downscaling: 'area' (averages, least noise, slowest), 'linear', 'nearest' (fastest, full-res noise)."}
      history: {type: integer, minimum: 1, description: "Frames of history of the background model."}
      var_threshold: {type: number, exclusiveMinimum: 0, description: "MOG2 squared Mahalanobis threshold (KNN: `dist2_threshold` below)."}
      dist2_threshold: {type: number, exclusiveMinimum: 0, description: "KNN squared distance threshold."}
      gauss_fg_rate: {type: number, minimum: 0, description: "gauss: learning rate of foreground pixels mean as a fraction of the background rate."}
      n_mixtures: {type: integer, minimum: 1, description: "MOG2 Gaussians per pixel."}
      detect_shadows: {type: boolean, description: "Let MOG2/KNN mark shadows (then removed from the foreground); slower."}
      background: {type: string, enum: [start, video], description: "Initial background: 'start' (temporal median of the warm-up frames) or 'video' (the frames stage's temporal median over the whole video: a slow object present at the start is not learnt as background)."}
      warmup_frames: {type: integer, minimum: 0, description: "Frames (every third of the first 3 x this many) used to learn the background first."}
      open_px: {type: integer, minimum: -1, description: "Morphological opening radius on the low-res mask (removes noise specks and satellite fragments; at scale 0.25 radius 1 also removes objects under ~12 px); 0 = off; -1 = auto: radius 1 when specks dominate the foreground of the warm-up frames (more than `speck_fraction` of the blobs have at most 2 low-res pixels), else off."}
      speck_fraction: {type: number, minimum: 0, maximum: 1, description: "Auto opening: fraction of tiny blobs above which the mask is opened."}
      close_px: {type: integer, minimum: 0, description: "Morphological closing radius on the low-res mask (joins fragments); 0 = off."}
      close_vertical_px: {type: integer, minimum: 0, description: "Vertical-only closing radius on the low-res mask: joins the stacked parts of upright objects (a person's top and legs) without joining side-by-side neighbours; 0 = off."}
      close_horizontal_px: {type: integer, minimum: 0, description: "Horizontal-only closing radius on the low-res mask: joins the parts of long, low objects (a ship's bow, superstructure and stern); 0 = off."}
      min_area: {type: number, minimum: 0, description: "Smallest blob area, full-res pixels."}
      max_area_fraction: {type: number, exclusiveMinimum: 0, maximum: 1, description: "Largest blob area as a fraction of the image (bigger = lighting change, ignored)."}
      refine: {type: boolean, description: "Refine each blob's centre and box at full resolution (difference to background)."}
      centre: {type: string, enum: [moments, box], description: "Reported object centre: 'moments' (centroid of the refined foreground) or 'box' (middle of its full-res bounding box, with its w, h: the middle of the visible extent, less biased by the mass distribution, more by noise at the edges). Association always follows the centroid."}
      refine_sigma: {type: number, minimum: 0, description: "Full-res refinement threshold in robust noise sigmas of the background difference."}
      refine_min_diff: {type: number, minimum: 0, description: "Lower bound of the refinement threshold, grey levels."}
      bg_update_every: {type: integer, minimum: 1, description: "Update the full-res background every this many frames (masked running average)."}
      bg_alpha: {type: number, minimum: 0, maximum: 1, description: "Running-average rate of the full-res background update."}
      gate_px: {type: number, exclusiveMinimum: 0, description: "Largest distance between a track's prediction and a detection it may take."}
      birth_gate_px: {type: number, exclusiveMinimum: 0, description: "Gate of tracks not yet confirmed (unknown velocity), pixels."}
      gate_sigma: {type: number, exclusiveMinimum: 0, description: "Gate in sigmas of the Kalman innovation (clipped to [min_gate_px, gate_px])."}
      min_gate_px: {type: number, minimum: 0, description: "Smallest gate radius."}
      process_noise: {type: number, minimum: 0, description: "Kalman acceleration noise, px / frame^2."}
      measurement_noise: {type: number, exclusiveMinimum: 0, description: "Kalman measurement noise, px."}
      appearance_weight: {type: number, minimum: 0, description: "Association cost per grey level of difference between a detection's mean foreground grey and the track's running mean, added to the distance (px); 0 = position only."}
      split_area_ratio: {type: number, minimum: 0, description: "A merged blob (holding two or more confirmed tracks' predictions) with a box area at least this many times the largest member's typical box is split: its full-res foreground pixels go to the nearest member (k-means seeded at the predictions), each measured at its part's centroid; 0 = off (members coast through the merge)."}
      split_min_aspect: {type: number, minimum: 0, description: "Split: only blobs whose members are all upright (typical box height at least this many times the width: people, not the part tracks of cars or ships); 0 = any shape."}
      split_assign: {type: string, enum: [kmeans, depth], description: "Split: how a merged blob's pixels are shared out: kmeans (nearest member in box units, seeded at the predictions) or depth (the members' predicted boxes; a pixel in several goes to the box reaching lowest in the image, the nearest object; ships in a band near the horizon)."}
      merge_rule: {type: string, enum: [inside, unclaimed], description: "When a detection counts as a merged blob (its tracks coast, or share it out with split_area_ratio): inside (its box holds the predictions of two or more confirmed tracks) or unclaimed (the same, but a prediction inside two boxes belongs only to the one the assignment gives it: an object half hidden behind another one, detected on its own, keeps its detection)."}
      split_r_scale: {type: number, exclusiveMinimum: 0, description: "Split: measurement noise of the parts, times measurement_noise."}
      min_hits: {type: integer, minimum: 1, description: "Detections a new track needs before it is confirmed."}
      detect_every: {type: integer, minimum: 1, description: "Detect and associate on every this many-th frame only (the others are decoded, their positions interpolated, score 0); 1 = every frame."}
      segment_every: {type: integer, minimum: 1, description: "Segment (background subtraction, morphology, connected components) only every this many-th processed frame; the frames between re-measure the last segmentation's blobs at full resolution (positions measured every frame, score 1). For objects moving less than one low-res pixel per frame; needs refine. 1 = every frame."}
      max_gap: {type: integer, minimum: 0, description: "Missed frames a confirmed track survives (coasting); such gaps are bridged."}
      link_gap: {type: integer, minimum: 0, description: "Track pieces separated by up to this many frames may be joined (0 = off)."}
      link_px: {type: number, minimum: 0, description: "Joining tolerance at a one-frame gap, pixels (constant-velocity extrapolation)."}
      link_px_per_frame: {type: number, minimum: 0, description: "Joining tolerance growth per frame of gap, pixels."}
      group_px: {type: number, minimum: 0, description: "Join tracks that are parts of one rigid object (a ship's hull and superstructure as separate blobs): boxes within this many pixels and a constant offset over their common frames give one track, the union of their boxes (0 = off; for sparse large objects, not crowds)."}
      group_tol_px: {type: number, minimum: 0, description: "Grouping: largest change of the offset between the two tracks (90th percentile), pixels."}
      group_min_s: {type: number, minimum: 0, description: "Grouping: shortest time two tracks must share, seconds."}
      group_min_overlap: {type: number, minimum: 0, maximum: 1, description: "Grouping: the shared frames must cover at least this fraction of the shorter track."}
      dup_px: {type: number, minimum: 0, description: "A track within this distance of a longer one over most of its frames is a duplicate."}
      dup_fraction: {type: number, minimum: 0, maximum: 1, description: "Fraction of a track's frames that must be close to a longer track to drop it."}
      min_duration_s: {type: number, minimum: 0, description: "Tracks shorter than this are dropped."}
      min_motion_px: {type: number, minimum: 0, description: "Tracks whose centre never moves further than this from its median are dropped."}
      csrt_detect_every: {type: integer, minimum: 1, description: "CSRT: run the detector every this many frames to start and check trackers."}
      csrt_min_area: {type: number, minimum: 0, description: "CSRT: smallest blob area that starts a tracker, full-res pixels."}
      csrt_max_unsupported: {type: integer, minimum: 0, description: "CSRT: detection rounds without a supporting blob after which a tracker stops."}
      csrt_max_trackers: {type: integer, minimum: 1, description: "CSRT: most simultaneous trackers (they are slow)."}
      csrt_template_size: {type: integer, minimum: 1, description: "CSRT: template size (OpenCV default 200; smaller is faster)."}
      decode_gray: {type: boolean, description: "Take the decoder's luma plane directly (FFmpeg, planar YUV; checked against the BGR frame, falls back to BGR + conversion) instead of decoding to BGR: faster."}
      reader_thread: {type: boolean, description: "Decode in a second thread while the first one tracks (overlaps decode and work)."}
      threads: {type: integer, minimum: 1, maximum: 3, description: "Threads of the per-frame pipeline (tracks identical for any value): 1 = one thread; 2 = a worker decodes and segments (downscale, background subtraction, morphology, labels) ahead of the main thread; 3 = decoding and segmentation in two workers. The tracking rule reserves this many cores (capped by --cores)."}
      min_frames: {type: integer, minimum: 1, description: "Videos with fewer frames are refused (status failed)."}
      decode_threads: {type: integer, minimum: 0, description: "FFmpeg decoding threads of the tracker capture (0 = FFmpeg default); the cores the rule reserves go to `threads`."}
      cv_threads: {type: integer, minimum: 0, description: "OpenCV worker threads while tracking (0 = OpenCV default); the cores the rule reserves go to `threads`."}
      decode_probe_frames: {type: integer, minimum: 0, description: "Frames decoded without processing, in chunks of 25 interleaved with the tracking, to measure the decode-only frame rate under the same load (0 = off)."}
  camera:
    type: object
    additionalProperties: false
    properties:
      video: {type: string, description: path of the camera's video file}
      tracks: {type: string, description: "CSV/Parquet/text of frame, x, y[, track_id] instead of a video (without track_id: one object, one row per frame; x = y = 0: no detection)"}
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
      tracking: {$ref: "#/definitions/tracking", description: per-camera override of the `tracking` section}
  dataset:
    type: object
    additionalProperties: false
    properties:
      twin:
        type: string
        enum: [croatia, newyork, timesq, aalshav, branhot, branpor, rottpor, texair, lauwhav]
        description: generate this synthetic twin instead of reading videos
      seed: {type: integer, minimum: 0, description: twin seed (defaults to the global seed)}
      duration: {type: number, exclusiveMinimum: 0, description: twin duration override (s)}
      cameras:
        type: object
        propertyNames: {pattern: "^[A-Za-z0-9-]+$"}
        additionalProperties: {$ref: "#/definitions/camera"}
      control_points: {type: string, description: "CSV with the header point_id, camera, x, y (distorted px; a point id is any text)"}
      ground_truth: {type: string, description: folder with cameras.json and objects.parquet}
      reference: {type: string, description: reference camera (default the first by name)}
      pairs:
        type: array
        items: {type: string, pattern: "^[A-Za-z0-9-]+__[A-Za-z0-9-]+$"}
        description: restrict the camera pairs (default all pairs)
      tracking: {$ref: "#/definitions/tracking", description: per-dataset override of the `tracking` section}
    oneOf:
      - required: [twin]
      - required: [cameras]
        not: {required: [twin]}
properties:
  seed: {type: integer, minimum: 0, default: 0}
  twins_dir: {type: string, default: results/twins}
  frames:
    type: object
    additionalProperties: false
    default: {}
    properties:
      n_samples: {type: integer, minimum: 3, default: 60}
      min_frames: {type: integer, minimum: 2, default: 10}
  tracking:
    $ref: "#/definitions/tracking"
    default: {}
    description: global tracker settings (overridden by datasets.<ds>.tracking, then datasets.<ds>.cameras.<cam>.tracking)
  scenes:
    type: object
    additionalProperties: false
    default: {}
    description: "named settings for kinds of scene, per stage; a stage section (global, dataset or camera) selects one with `scene: <name>`"
    properties:
      tracking:
        type: object
        default: {}
        description: "tracker presets ({name: tracking settings}); a preset cannot itself select a scene"
        propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
        additionalProperties: {$ref: "#/definitions/tracking"}

  recordings:
    type: object
    default: {}
    description: "live streams to record with `snakemake recordings/<name>` (rules/record.smk, webcam3d.app.record)"
    propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
    additionalProperties:
      type: object
      additionalProperties: false
      required: [url, duration]
      properties:
        url: {type: string, pattern: "^(https?|rtsp|file)://", description: "http(s)://, rtsp:// or file:// URL OpenCV/FFmpeg can open"}
        duration: {type: number, exclusiveMinimum: 0, description: seconds to record}
        segment: {type: number, exclusiveMinimum: 0, default: 300, description: segment length (s)}
        fps: {type: number, exclusiveMinimum: 0, description: "nominal fps, stored in recording.json (default the stream's)"}
        reconnect_wait: {type: number, minimum: 0, default: 1.0, description: seconds between reconnect attempts}
        credentials_env: {type: string, pattern: "^[A-Za-z_][A-Za-z0-9_]*$", description: "environment variable holding user:password for the url (kept out of every file)"}
        credentials_file: {type: string, minLength: 1, description: "file whose first line is user:password for the url (kept out of every file)"}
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
        default: {presets: [sift-mutual], resolutions: [null], max_long_side: 1920}
        properties:
          presets:
            type: array
            minItems: 1
            items: {type: string, enum: [sift, sift-plus, sift-mutual, aliked+lightglue, aliked+lightglue-1024, disk+lightglue, aliked+lightglue-ms]}
            description: matcher presets (webcam3d.matching.CONFS), their matches pooled
          resolutions:
            type: array
            minItems: 1
            items: {type: [integer, "null"], minimum: 64}
            description: working resolution (long side, px; null = original) per scale, pooled
          max_long_side:
            type: [integer, "null"]
            minimum: 64
            default: 1920
            description: cap of every working resolution (long side, px; null = no cap); a larger image is downscaled to it, keypoints scaled back
          sift: {type: object, description: SiftConf overrides (n_features, ratio, contrast_threshold, root_sift, mutual)}
          learned: {type: object, description: LearnedConf overrides (features, aliked_model, max_keypoints, ...)}
      learned:
        <<: *matcher_section
        default: {presets: [aliked+lightglue], resolutions: [null], max_long_side: 1920}
  reconstruction:
    type: object
    additionalProperties: false
    default: {}
    description: per dataset and variant factor-graph reconstruction (webcam3d.recon)
    properties:
      variants:
        type: array
        minItems: 1
        items: {type: string, pattern: "^(single|two)-(ransac|magsac)-(SO|DO|SD_un|SD_sc)$"}
        default: [single-ransac-SO, single-ransac-DO, single-ransac-SD_un, single-ransac-SD_sc, single-magsac-SO, single-magsac-DO, single-magsac-SD_un, single-magsac-SD_sc, two-ransac-SO, two-ransac-DO, two-ransac-SD_un, two-ransac-SD_sc, two-magsac-SO, two-magsac-DO, two-magsac-SD_un, two-magsac-SD_sc]
      matchers:
        type: array
        items: {type: string, enum: [sift, learned]}
        default: [sift, learned]
      knot_spacing_s: {type: number, exclusiveMinimum: 0, default: 0.5}
      gap_split_s: {type: number, exclusiveMinimum: 0, default: 3.0}
      interp_max_gap_s: {type: number, exclusiveMinimum: 0, default: 0.25}
      motion_sigma_rel: {type: number, exclusiveMinimum: 0, default: 0.02}
      init_thr_px: {type: number, exclusiveMinimum: 0, default: 2.0}
      outlier_px: {type: number, exclusiveMinimum: 0, default: 4.0}
      min_init_corr: {type: integer, minimum: 8, default: 15}
      min_register: {type: integer, minimum: 6, default: 12}
      ba_rounds: {type: integer, minimum: 1, default: 3}
      max_iterations: {type: integer, minimum: 1, default: 30}
      final_rel_tol: {type: number, exclusiveMinimum: 0, default: 1.0e-5}
      final_rel_tol_dynamic: {type: number, exclusiveMinimum: 0, default: 1.0e-3}
      final_max_iterations: {type: integer, minimum: 1, default: 100}
      final_work: {type: number, minimum: 0, default: 0.5}
      local_iterations: {type: integer, minimum: 1, default: 5}
      rel_tol: {type: number, exclusiveMinimum: 0, default: 1.0e-3}
      max_obs_per_span: {type: integer, minimum: 0, default: 8}
      sigma_px: {type: number, exclusiveMinimum: 0, default: 1.0}
      loss: {type: string, enum: [huber, cauchy, none], default: huber}
      loss_scale: {type: number, exclusiveMinimum: 0, default: 2.0}
      f_prior_rel: {type: number, exclusiveMinimum: 0, default: 0.2}
      f_prior_from_calibration: {type: boolean, default: true}
      f_prior_inflation: {type: number, exclusiveMinimum: 0, default: 2.0}
      k_prior: {type: number, exclusiveMinimum: 0, default: 0.2}
      pp_prior_px: {type: number, minimum: 0, default: 0.0}
      init_fit_tol: {type: number, minimum: 1, default: 1.25}
      ambiguity_cheirality_margin: {type: number, minimum: 0, maximum: 1, default: 0.05}
      ambiguity_fit_margin: {type: number, minimum: 0, maximum: 1, default: 0.05}
      object_min_inlier_frac: {type: number, minimum: 0, maximum: 1, default: 0.9}
      object_max_median_px: {type: number, exclusiveMinimum: 0, default: 1.0}
      sanity_max_e_cp_px: {type: number, exclusiveMinimum: 0, default: 10.0}
      sanity_max_e_traj_px: {type: number, exclusiveMinimum: 0, default: 5.0}
      sanity_min_front: {type: number, minimum: 0, maximum: 1, default: 0.9}
      sanity_max_focal_sigmas: {type: number, exclusiveMinimum: 0, default: 4.0}
      sanity_max_scene_baseline: {type: number, exclusiveMinimum: 0, default: 10000.0}
      sanity_max_tdir_sigma_deg: {type: number, exclusiveMinimum: 0, default: 3.0}
      sanity_max_focal_sigma_rel: {type: number, exclusiveMinimum: 0, default: 0.075}
      plane_prior: {type: boolean, default: true}
      plane_prior_sigma_deg: {type: number, exclusiveMinimum: 0, default: 1.0}
      plane_prior_max_dev_deg: {type: number, exclusiveMinimum: 0, maximum: 45, default: 15.0}
      plane_prior_thr_rel: {type: number, exclusiveMinimum: 0, default: 0.005}
      plane_prior_step: {type: number, exclusiveMinimum: 0, maximum: 0.5, default: 0.05}
      plane_prior_max_iter: {type: integer, minimum: 1, default: 4}
      plane_prior_probe_obs_per_span: {type: integer, minimum: 0, default: 3}
      plane_prior_work: {type: number, minimum: 0, default: 0.2}
      plane_prior_max_residual_deg: {type: number, exclusiveMinimum: 0, default: 2.0}
      plane_prior_max_change: {type: number, exclusiveMinimum: 0, default: 0.4}
      plane_prior_stop_change: {type: number, exclusiveMinimum: 0, default: 0.6}
      plane_prior_max_sigma_rel: {type: number, exclusiveMinimum: 0, default: 0.05}
      plane_prior_min_cost_rise: {type: number, minimum: 0, default: 0.01}
      plane_prior_min_aspect: {type: number, minimum: 0, maximum: 1, default: 0.2}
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
      seed: {type: integer, minimum: 0, default: 0}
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
          min_grid_cells: {type: integer, minimum: 0, default: 4}
          min_inlier_ratio: {type: number, minimum: 0, maximum: 1, default: 0.25}
          min_inliers_any_ratio: {type: integer, minimum: 0, default: 150}
          n_bootstrap: {type: integer, minimum: 0, default: 50}
          bootstrap_fraction: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.7}
          min_stability: {type: number, minimum: 0, maximum: 1, default: 0.6}
          max_bootstrap_sampson_px: {type: number, exclusiveMinimum: 0, default: 2.0}
          max_bootstrap_epipole_deg: {type: number, exclusiveMinimum: 0, maximum: 90, default: 25.0}
          min_inliers_unstable_f: {type: integer, minimum: 0, default: 50}
          max_homography_fraction: {type: number, minimum: 0, maximum: 1, default: 0.9}
          min_confirm_frequency: {type: number, minimum: 0, maximum: 1, default: 0.5}
          stable_frequency: {type: number, minimum: 0, maximum: 1, default: 0.8}
          max_contested_parallax: {type: number, minimum: 0, maximum: 1, default: 0.5}
          min_parallax_inliers: {type: integer, minimum: 0, default: 5}
  calibration:
    type: object
    additionalProperties: false
    default: {}
    description: self-calibration (webcam3d.calib), single view and two views
    properties:
      matcher: {type: string, enum: [sift, learned], default: learned, description: matches feeding two-view calibration}
      estimator: {type: string, enum: [ransac, magsac], default: magsac}
      anchor_single: {type: boolean, default: true, description: anchor two-view focals on reliable single-view focals when F alone is unstable}
      two_view:
        type: object
        additionalProperties: false
        default: {}
        properties:
          threshold_px: {type: number, exclusiveMinimum: 0, default: 2.0}
          max_iters: {type: integer, minimum: 12, default: 20000}
          confidence: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.999}
          lo_samples: {type: integer, minimum: 0, default: 30}
          min_inliers: {type: integer, minimum: 12, default: 30}
          min_coverage: {type: number, minimum: 0, maximum: 1, default: 0.05}
          lam_min: {type: number, default: -0.7}
          lam_max: {type: number, default: 1.0}
          max_rel_focal_std: {type: number, exclusiveMinimum: 0, default: 0.15}
          min_axes_distance: {type: number, minimum: 0, default: 0.02}
          max_homography_fraction: {type: number, minimum: 0, maximum: 1, default: 0.85}
          max_anchor_residual: {type: number, exclusiveMinimum: 0, default: 0.05}
          pp_radius_frac: {type: number, minimum: 0, maximum: 0.2, default: 0.01, description: plausible principal-point error (fraction of the long side)}
          max_pp_sensitivity: {type: number, exclusiveMinimum: 0, default: 0.10, description: focal change under that error above this -> unreliable}
          homography_distortion: {type: boolean, default: true, description: distortions from a homography when one explains the inliers}
          homography_fit_px: {type: number, minimum: 0, default: 2.0, description: the homography distortions are fitted on matches within this (px) of it}
          n_bootstrap: {type: integer, minimum: 0, default: 40, description: inlier resamples for the focal stability check (0 off)}
          max_distortion_disagreement: {type: number, exclusiveMinimum: 0, default: 0.02, description: two-view vs single-view (status ok) distortion at the image corner / long side above this -> unreliable}
          max_bootstrap_spread: {type: number, exclusiveMinimum: 0, default: 0.10, description: half 16-84 % range of bootstrap focals / focal above this -> unreliable}
          line_distortion_max_cost_increase: {type: number, minimum: 0, default: 0.25, description: "a camera's line-based (single-view) distortion replaces the pair's when holding it raises the robust Sampson cost by less than this (relative; 0: never)"}
      single:
        type: object
        additionalProperties: false
        default: {}
        properties:
          blur_sigma: {type: number, minimum: 0, default: 1.0, description: Gaussian blur (px) of the gradient that line-segment points are moved to}
          segment_min_px: {type: number, minimum: 1, default: 10.0, description: shorter LSD line segments are dropped (px per 1000 px of the long side)}
          trim_px: {type: number, minimum: 0, default: 2.0, description: points dropped at both ends of each line segment (px)}
          link_gap_frac: {type: number, minimum: 0, default: 0.012, description: segments whose ends are this close (fraction of the long side) may continue each other}
          link_turn_deg: {type: number, minimum: 0, maximum: 90, default: 12.0, description: ... when their directions turn by at most this (degrees)}
          min_arc_px: {type: number, minimum: 5, default: 40.0}
          line_rms_px: {type: number, exclusiveMinimum: 0, default: 1.0}
          lam_min: {type: number, default: -0.7}
          lam_max: {type: number, default: 0.5}
          min_arcs: {type: integer, minimum: 2, default: 8}
          vp_angle_deg: {type: number, exclusiveMinimum: 0, default: 1.5}
          ortho_tol_deg: {type: number, exclusiveMinimum: 0, default: 4.0}
          max_rel_focal_std: {type: number, exclusiveMinimum: 0, default: 0.04, description: focal 1-sigma (vanishing points and principal point) / focal above this -> unreliable}
          pp_radius_frac: {type: number, minimum: 0, maximum: 0.2, default: 0.01, description: plausible principal-point error (fraction of the long side) included in the focal 1-sigma}
          max_triplet_sigma: {type: number, exclusiveMinimum: 0, default: 2.5, description: orthogonal triplet whose pairwise focals disagree by more than this many sigma -> unreliable}
          rival_score_ratio: {type: number, exclusiveMinimum: 0, default: 0.5, description: another orthogonal pair of vanishing points whose focal disagrees by more than max_triplet_sigma and max_rel_focal_std and that scores at least this fraction of the chosen pair's score -> unreliable}
          max_arc_rms_px: {type: number, exclusiveMinimum: 0, description: an arc must fit a circle in the distorted image within this rms (px)}
          max_arc_points: {type: integer, minimum: 3, description: the distortion search scores each arc on at most this many of its points}
          lam_grid: {type: integer, minimum: 2, description: "distortion values searched between lam_min and lam_max"}
          vp_lam_window: {type: number, minimum: 0, default: 0.08, description: "the distortion is refined by the lines' straightness and convergence to their vanishing points together, within this of the straightness-only estimate (0: off)"}
          vp_hypotheses: {type: integer, minimum: 1, description: vanishing-point hypotheses sampled}
          vp_max: {type: integer, minimum: 1, description: most vanishing points kept}
          vp_min_lines: {type: integer, minimum: 2, description: fewest lines supporting a vanishing point}
          f_min_scaled: {type: number, exclusiveMinimum: 0, description: "smallest plausible focal, in units of half the long image side"}
          f_max_scaled: {type: number, exclusiveMinimum: 0, description: "largest plausible focal, in the same units"}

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
      use_two_view: {type: boolean, default: true, description: "when calib_single is not ok for both cameras: undistort tracks with calib_two_view.json's k_a / k_b and use its F as the static F"}
      max_residual_frames: {type: number, exclusiveMinimum: 0, default: 2.0, description: joint solve pair rejection (frames of the faster camera)}
      cycle_tol_frames: {type: number, exclusiveMinimum: 0, default: 2.0, description: "joint solve: an ambiguous pair's candidate edge is used only when it closes a triangle of pairs within this (frames of the triangle's fastest camera)"}
      candidates: {type: boolean, default: true, description: "an ambiguous pair still refines its best peak as a candidate edge for the cycle check (more than two cameras)"}
      search_range_s: {type: number, exclusiveMinimum: 0, default: 180.0, description: "offsets searched: |offset| <= this (s)"}
      coarse_step_s: {type: number, exclusiveMinimum: 0, default: 0.2, description: "grid step of the coarse offset search (s)"}
      fine_step_s: {type: number, exclusiveMinimum: 0, default: 0.02, description: "grid step around each peak (s)"}
      fine_coarsen: {type: integer, minimum: 1, default: 1, description: "fine search: first every fine_coarsen-th step, then fine_step_s around its best"}
      sample_hz: {type: number, exclusiveMinimum: 0, default: 10.0, description: "samples per second of camera a's tracks"}
      smooth_s: {type: number, exclusiveMinimum: 0, default: 0.1, description: "time scale of the smoothing splines (s)"}
      max_gap_s: {type: number, exclusiveMinimum: 0, default: 1.0, description: "split tracks at gaps longer than this (s)"}
      min_track_s: {type: number, exclusiveMinimum: 0, default: 1.0, description: "drop track segments shorter than this (s)"}
      inlier_px: {type: number, exclusiveMinimum: 0, default: 3.0, description: "epipolar inlier threshold (Sampson, px) for fine search and refinement"}
      coarse_inlier_px: {type: number, exclusiveMinimum: 0, default: 8.0, description: "threshold on the coarse grid (misalignment up to step/2)"}
      cell_px: {type: number, exclusiveMinimum: 0, default: 10.0, description: "size of the cells counted by the support score (px)"}
      score: {type: string, enum: [pairs, cells], default: pairs, description: "support score: distinct cells of consistent track pairs (pairs) or of all inliers (cells)"}
      score_pair_ratio: {type: number, minimum: 0, maximum: 1, default: 0.5, description: "pairs: a segment pair counts when this share of its overlapping samples are inliers"}
      score_pair_min: {type: integer, minimum: 1, default: 5, description: "pairs: ... and at least this many inlier samples"}
      max_points: {type: integer, exclusiveMinimum: 0, default: 600, description: "correspondences per MAGSAC++ run (random subset beyond), fine search"}
      ransac_iters: {type: integer, exclusiveMinimum: 0, default: 400, description: ""}
      coarse_max_points: {type: integer, exclusiveMinimum: 0, default: 250, description: "the same on the coarse grid"}
      coarse_ransac_iters: {type: integer, exclusiveMinimum: 0, default: 150, description: ""}
      n_peaks: {type: integer, exclusiveMinimum: 0, default: 5, description: ""}
      peak_nms_s: {type: number, exclusiveMinimum: 0, default: 1.0, description: "peaks closer than this are one peak"}
      min_peak_ratio: {type: number, exclusiveMinimum: 0, default: 1.3, description: "best peak / second peak (fine scores), else ambiguous"}
      min_peak_ratio_trajectory: {type: number, exclusiveMinimum: 0, default: 2.0, description: "the same for F or H fitted to the trajectories alone"}
      refine_max_samples: {type: integer, exclusiveMinimum: 0, default: 4000, description: "correspondences used per refinement step (even subset)"}
      pair_hyp_multiplicity: {type: number, exclusiveMinimum: 0, default: 2.0, description: "candidates per sample of a above which track-pair H hypotheses replace MAGSAC++"}
      pair_hyp_max: {type: integer, exclusiveMinimum: 0, default: 40, description: "track-pair hypotheses per offset (half on the coarse grid)"}
      parallax: {type: boolean, default: true, description: "plane + parallax model F = [e_b]_x H when a homography explains the verified static matches"}
      parallax_hyp: {type: integer, exclusiveMinimum: 0, default: 12, description: "plane + parallax: epipole hypotheses (best candidate track pairs) scored per offset, coarse grid"}
      parallax_hyp_fine: {type: integer, exclusiveMinimum: 0, default: 4, description: "plane + parallax: the same on the fine grids"}
      parallax_coarse_samples: {type: integer, exclusiveMinimum: 0, default: 500, description: "plane + parallax: samples of a used by the coarse search"}
      parallax_fine_samples: {type: integer, exclusiveMinimum: 0, default: 1000, description: "plane + parallax: samples of a used by the fine search"}
      parallax_fine_peaks: {type: integer, exclusiveMinimum: 0, default: 3, description: "plane + parallax: coarse peaks searched again on the fine grid (best and rivals)"}
      static_H_px: {type: number, exclusiveMinimum: 0, default: 2.0, description: "inlier threshold of the static homography fitted to the verified matches (px)"}
      static_H_min_inliers: {type: integer, exclusiveMinimum: 0, default: 30, description: "static matches a homography must explain to be used"}
      peak_hill_share: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.8, description: "plane + parallax: the best peak's hill is where the coarse score >= this share of it"}
      max_hill_s: {type: number, exclusiveMinimum: 0, default: 8.0, description: "plane + parallax: a hill wider than this (s) is a flat score curve: the pair fails"}
      rate_hold_z: {type: number, minimum: 0, default: 3.0, description: "a refined rate within this many sigmas of the nominal fps ratio is held at nominal (0: never)"}
      coarse_max_samples: {type: integer, exclusiveMinimum: 0, default: 500, description: "samples of a used on the coarse grid (even subset)"}
      fine_max_samples: {type: integer, exclusiveMinimum: 0, default: 2500, description: "samples of a used by the fine search (even subset)"}
      max_rate_change: {type: number, exclusiveMinimum: 0, default: 0.01, description: "a refined rate further than this from nominal (relative) fails the pair"}
      check_static: {type: boolean, default: true, description: "also run the trajectory models when a static F is given, to vet it"}
      static_min_share: {type: number, exclusiveMinimum: 0, default: 0.25, description: "static F support must reach this share of the trajectory model's"}
      models: {type: array, items: {enum: [F, H]}, minItems: 1, default: [F, H], description: "trajectory-only models tried when no static F (H: planar motion)"}
      stop_at_good_model: {type: boolean, default: true, description: "trajectory models searched H first; a good H peak ends the search (F is degenerate for planar motion)"}
      min_support: {type: integer, exclusiveMinimum: 0, default: 20, description: "distinct cells with inliers at the best offset, else failed"}
      refine_iters: {type: integer, exclusiveMinimum: 0, default: 4, description: "robust least-squares rounds per refinement"}
      refine_rounds: {type: integer, minimum: 0, default: 4, description: "refinements on the associated track pairs, until they no longer change"}
      refine_rate: {type: boolean, default: true, description: "refine the rate (alpha ratio) jointly with the offset"}
      min_pair_inliers: {type: integer, exclusiveMinimum: 0, default: 20, description: "inlier samples (at sample_hz) for a track pair to be reported as associated"}
      min_pair_ratio: {type: number, exclusiveMinimum: 0, default: 0.8, description: "inlier fraction of a track pair's overlapping samples"}
      pair_median_sigmas: {type: number, exclusiveMinimum: 0, default: 3.0, description: "a pair's median residual must be below this many fit sigmas"}
  datasets:
    type: object
    default: {}
    propertyNames: {pattern: "^[A-Za-z0-9_-]+$"}
    additionalProperties: {$ref: "#/definitions/dataset"}
