# webcam3d defaults. Every key is documented and validated in workflow/schemas/config.schema.yaml.
# Datasets live in config/datasets.yaml; add your own with `--configfile my.yaml`.

seed: 0                      # seeds every random choice (twins, RANSAC, sampling)
twins_dir: results/twins     # where synthetic twins are generated

frames:
  n_samples: 60              # frames sampled evenly over each video (background, matching)
  min_frames: 10             # a video with fewer frames is rejected with a clear error

tracking:                    # per camera 2D tracks (webcam3d.tracking); override per dataset
  preset: mog2               # with datasets.<ds>.tracking or per camera with
                             # datasets.<ds>.cameras.<cam>.tracking; tracker presets mog2 | knn | gauss | csrt
                             # (webcam3d.tracking.CONFS), `scene: <name>` picks settings from scenes.tracking,
                             # any webcam3d.tracking.TrackerConf key may be set (e.g. max_gap: 10)
  detect_every: 2            # detect on every 2nd frame, interpolate the others (score 0): about half
                             # the cost (benchmarks/tracking.py); 1 = every frame
  threads: 2                 # cores per camera's tracking: a worker thread decodes and segments while
                             # the main thread associates (identical tracks for any value); the rule
                             # reserves them (capped by --cores); not a param: changing it reruns nothing
  split_area_ratio: 0.0      # > 0: a merged blob this many times a member track's box is split among
  split_min_aspect: 2.0      # the tracks it holds when they are upright (people); 0.0 = off (the
                             # members coast through the merge)

scenes:                      # named settings for kinds of scene; a stage section (global, dataset or
  tracking:                  # camera) selects one with `scene: <name>`, and its own keys win
    ships:                   # ships: slow hulls that must not fade into the background model
      background: video      # initial background from the whole video (a ship present at the start is not in it)
      history: 5000          # long background memory: a slow hull does not fade into the model
      centre: box            # report the middle of the visible extent (a hull's centroid sits where it contrasts most)
    slow_ships:              # ships moving less than one low-res pixel per frame: as ships, and
      segment_every: 2       # segmenting every 2nd processed frame (the others re-measure its blobs)
      background: video
      history: 5000
      centre: box
    crowd:                   # dense pedestrian crowds: people merge into one blob often
      detect_every: 1        # detect on every frame (no interpolated positions)
      split_area_ratio: 2.0  # merged blobs of upright people are split among the tracks they hold
    distant_aircraft:        # planes of a few pixels far away: finer detection
      scale: 0.5             # background subtraction at half resolution
      open_px: 0             # no opening (it would remove the planes)
      min_area: 4            # blobs from 4 px
      method: gauss          # one running Gaussian per pixel (cheaper than MOG2)

matching:                    # per pair tentative matches (rules/matching.smk, webcam3d.matching)
  dedup_px: 1.5              # pooled matches closer than this in both images count once
  extra_frames: 0            # also match this many sampled video frames per pair (pooled)
  sift:                      # the `sift` matcher: presets pooled, see webcam3d.matching.CONFS
    presets: [sift-mutual]   # RootSIFT, ratio 0.8, mutual NN ([sift]: the plain OpenCV baseline)
    resolutions: [null]      # long image side per scale (null = original size), pooled
    max_long_side: 1920      # cap of the working resolution: larger images are downscaled to it
  learned:                   # the `learned` matcher (ALIKED+LightGlue default, weights offline)
    presets: [aliked+lightglue]
    resolutions: [null]      # original size (a downscaled image loses small overlaps) ...
    max_long_side: 1920      # ... up to this long side: bounds time and memory for any input size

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
    min_grid_cells: 4        # grid cells holding >= 2 inliers, each image
    min_inlier_ratio: 0.25   # inliers / tentatives below this -> unreliable ...
    min_inliers_any_ratio: 150  # ... unless at least this many inliers
    n_bootstrap: 50            # resampled F's (also give each inlier's acceptance frequency)
    bootstrap_fraction: 0.7
    min_stability: 0.6       # mean Jaccard of bootstrap inlier sets
    max_bootstrap_sampson_px: 2.0   # inliers' median Sampson distance to resampled F's
    max_bootstrap_epipole_deg: 25.0 # epipoles moving more under resampling -> f_status unstable (a flag) ...
    min_inliers_unstable_f: 50      # ... and, with fewer inliers than this, status unreliable
    max_homography_fraction: 0.9    # F inliers on one homography -> f_status degenerate (a flag)
    min_confirm_frequency: 0.5      # inliers accepted by fewer of the resampled F's are dropped (not verified)
    stable_frequency: 0.8           # inliers off the dominant homography accepted by fewer are "contested" ...
    max_contested_parallax: 0.5     # ... half of them or more: F ambiguous -> unreliable ...
    min_parallax_inliers: 5         # ... when at least this many inliers lie off the homography

calibration:                 # self-calibration (rules/calibration.smk, webcam3d.calib)
  matcher: learned           # verified matches that feed two-view calibration: matcher ...
  estimator: magsac          # ... and estimator (falls back to the tentative matches when not ok)
  anchor_single: true        # two-view: when F gives no stable pair of focals, keep a camera's
                             # single-view focal (status ok) and take the other one from F
  two_view:                  # webcam3d.calib.options.TwoViewConf (all keys optional)
    threshold_px: 2.0        # inlier threshold, distorted Sampson error (px)
    min_inliers: 30
    min_coverage: 0.05       # inliers' convex hull / image area below this -> unreliable
    max_rel_focal_std: 0.15  # focal 1-sigma / focal above this -> unreliable (degenerate geometry)
    pp_radius_frac: 0.01     # plausible principal-point error (fraction of the long side) ...
    max_pp_sensitivity: 0.10 # ... a focal moving more than this under it -> unreliable
    n_bootstrap: 40          # inlier resamples: focal spread (half 16-84 %) above
    max_bootstrap_spread: 0.10  # this -> unreliable
    homography_distortion: true # one homography explains the inliers: distortions from it
    line_distortion_max_cost_increase: 0.25 # a camera's single-view (line) distortion replaces the pair's
                             # when holding it raises the robust Sampson cost by less than this
  single:                    # webcam3d.calib.single_view.SingleViewConf (all keys optional)
    line_rms_px: 1.0         # an arc is straight when its rms residual is below this (px)
    vp_angle_deg: 1.5        # line to vanishing point consistency (degrees)
    max_rel_focal_std: 0.04  # focal 1-sigma / focal above this -> unreliable (2.5 sigma within the 10 % target)
    pp_radius_frac: 0.01     # plausible principal-point error (fraction of the long side), part of that 1-sigma
    max_triplet_sigma: 2.5   # orthogonal triplet whose pairwise focals disagree by more sigma (~99 %) -> unreliable

sync:                        # webcam3d.sync (trajectory-based synchronisation)
  static_F: {matcher: learned, estimator: magsac}  # verified static F used when its status is ok (null: trajectories only)
  use_calibration: true      # undistort tracks with calib_single.json when present and ok
  use_two_view: true         # else undistort with calib_two_view.json's k_a/k_b and use its F as the static F
  max_residual_frames: 2.0   # joint solve: drop pairs whose residual exceeds this (frames of the faster camera)
  cycle_tol_frames: 2.0      # joint solve: an ambiguous pair's candidate is used only when it closes a triangle within this (frames of the fastest camera; > 2 cameras)
  search_range_s: 180.0      # offsets searched: |offset| <= this (s)
  coarse_step_s: 0.2         # grid step of the coarse offset search (s)
  fine_step_s: 0.02          # grid step around each peak (s)
  fine_coarsen: 1            # fine search: first every n-th step, then fine_step_s around its best (> 1 is cheaper but can miss rival peaks: less conservative peak ratios)
  sample_hz: 10.0            # samples per second of camera a's tracks
  coarse_max_samples: 500    # samples of a used on the coarse grid (even subset)
  fine_max_samples: 2500     # samples of a used by the fine search (even subset)
  smooth_s: 0.1              # time scale of the smoothing splines (s)
  max_gap_s: 1.0             # split tracks at gaps longer than this (s)
  min_track_s: 1.0           # drop track segments shorter than this (s)
  inlier_px: 3.0             # epipolar inlier threshold (Sampson, px) for fine search and refinement
  coarse_inlier_px: 8.0      # threshold on the coarse grid (misalignment up to step/2)
  cell_px: 10.0              # size of the cells counted by the support score (px)
  score: pairs               # support: cells of consistent track pairs (pairs) or of all inliers (cells)
  score_pair_ratio: 0.5      # pairs: a segment pair counts when this share of its overlapping samples are inliers
  score_pair_min: 5          # pairs: ... and at least this many inlier samples
  max_points: 600            # correspondences per MAGSAC++ run (random subset beyond), fine search
  ransac_iters: 400
  coarse_max_points: 250     # the same on the coarse grid
  coarse_ransac_iters: 150
  n_peaks: 5
  peak_nms_s: 1.0            # peaks closer than this are one peak
  min_peak_ratio: 1.3        # best peak / second peak (fine scores), else ambiguous
  min_peak_ratio_trajectory: 2.0  # ... for F, H and the plane + parallax epipole fitted to the trajectories (chance pairings of tracks score higher than with a static F)
  models: [F, H]             # trajectory-only models tried when no static F (H: planar motion)
  stop_at_good_model: true   # trajectory models searched H first; a good (distinct) H peak ends the search (F degenerate for planar motion)
  check_static: true         # vet a good static F: trajectory models fitted at its peak must not explain far more
  static_min_share: 0.25     # static F support must reach this share of the trajectory model's
  min_support: 20            # distinct cells with inliers at the best offset, else failed
  refine_iters: 4
  refine_rounds: 4           # refinements on the associated track pairs, until they no longer change
  refine_max_samples: 4000   # correspondences used per refinement step (even subset)
  pair_hyp_multiplicity: 2.0  # candidates per sample of a above which track-pair H hypotheses replace MAGSAC++
  pair_hyp_max: 40           # track-pair hypotheses per offset (half on the coarse grid)
  parallax: true             # plane + parallax model F = [e_b]_x H when a homography explains the static matches
  parallax_hyp: 12           # plane + parallax: epipole hypotheses scored per offset (coarse grid)
  parallax_hyp_fine: 4       # ... on the fine grids
  parallax_coarse_samples: 500  # plane + parallax: samples of a used by the coarse search (a candidate track pair needs 2 x score_pair_min of them)
  parallax_fine_samples: 1000  # plane + parallax: samples of a used by the fine search
  parallax_fine_peaks: 3     # plane + parallax: coarse peaks searched again on the fine grid (best and rivals)
  static_H_px: 2.0           # inlier threshold of the static homography fitted to the verified matches (px)
  static_H_min_inliers: 30   # static matches a homography must explain to be used
  peak_hill_share: 0.8       # plane + parallax: the best peak's hill is where the coarse score >= this share of it
  max_hill_s: 8.0            # plane + parallax: a hill wider than this (s) is a flat score curve: the pair fails
  rate_hold_z: 3.0           # a refined rate within this many sigmas of the nominal fps ratio is held at nominal (0: never)
  refine_rate: true          # refine the rate (alpha ratio) jointly with the offset
  max_rate_change: 0.01      # a refined rate further than this from nominal (relative) fails the pair
  min_pair_inliers: 20       # inlier samples (at sample_hz) for a track pair to be reported as associated
  min_pair_ratio: 0.8        # inlier fraction of a track pair's overlapping samples
  pair_median_sigmas: 3.0    # a pair's median residual must be below this many fit sigmas
  candidates: true           # an ambiguous pair still refines its best peak as a candidate edge (status unreliable) for the cycle check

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
  max_iterations: 30         # Levenberg-Marquardt iteration cap of the structure-only trajectory refinement (SO)
  final_rel_tol: 1.0e-5      # the final BA rounds of SO stop when a step lowers the error by less than this fraction
  final_rel_tol_dynamic: 1.0e-3  # ... of DO, SD_un, SD_sc (a tighter tolerance lets a weakly constrained focal drift)
  final_max_iterations: 100  # ... or after this many LM iterations
  final_work: 0.5            # ... or after this many million residual rows x LM iterations (each round; 0 = none): a deterministic budget, not CPU seconds
  local_iterations: 5        # LM iteration cap of the intermediate BAs (after each camera registration)
  rel_tol: 1.0e-3            # an intermediate BA stops when an LM step lowers the error by less than this fraction
  max_obs_per_span: 8        # spline observations kept per camera and knot span (evenly spaced); 0 = all
  sigma_px: 1.0              # observation noise
  loss: huber                # robust loss per observation: huber, cauchy, none
  loss_scale: 2.0            # robust loss scale (in sigmas)
  f_prior_rel: 0.2           # focal prior sigma, fraction of the initial focal
  f_prior_from_calibration: true  # where the calibration reports a focal sigma (f_std), the prior uses it instead
  f_prior_inflation: 2.0     # ... times this (floor 1 %, ceiling f_prior_rel)
  k_prior: 0.2               # distortion prior sigma (division k, focal-normalised)
  pp_prior_px: 0.0           # principal point prior sigma (px); 0 = held at the image centre
  init_fit_tol: 1.25         # initial relative poses within this factor of the best Sampson median compete
  ambiguity_cheirality_margin: 0.05  # ... and with as many points in front (within this fraction): unreliable (ambiguous)
  ambiguity_fit_margin: 0.05 # both are grown to a full reconstruction; one wins if its median reprojection error is this much smaller
  object_min_inlier_frac: 0.9  # an associated object with fewer observations within outlier_px is dropped (wrong association); 0 = off
  object_max_median_px: 1.0  # ... or with a larger median reprojection error (and > 2 x the median over all objects)
  sanity_max_e_cp_px: 10.0   # a variant whose mean control-point error exceeds this is failed
  sanity_max_e_traj_px: 5.0  # ... whose median trajectory reprojection error exceeds this is failed
  sanity_min_front: 0.9      # ... with less than this fraction of the structure in front of its cameras is failed
  sanity_max_focal_sigmas: 4.0  # ... whose focal lies this many prior sigmas from a calibration that reported one is unreliable
  sanity_max_scene_baseline: 10000.0  # ... whose median scene distance exceeds this many baselines is failed
  sanity_max_tdir_sigma_deg: 3.0  # ... whose translation direction 1-sigma (final BA marginals at sigma_px) exceeds this is unreliable
  sanity_max_focal_sigma_rel: 0.075  # ... or whose focal 1-sigma (same marginals, fraction of the focal) exceeds this
  # ground-plane prior (SD_un, SD_sc; SO and DO only probe whether the focal is observable; webcam3d.recon.planes): objects move on the ground, which is level, and the
  # dominant static planes are the ground or plumb walls, so the trajectory plane is parallel or perpendicular to each;
  # fixes the focal along the family of equally fitting reconstructions of near-degenerate pairs
  plane_prior: true
  plane_prior_sigma_deg: 1.0       # how far ground and walls are believed to be from level / plumb
  plane_prior_max_dev_deg: 15.0    # a static plane this close to parallel (perpendicular) to the trajectory plane is taken as such
  plane_prior_thr_rel: 0.005       # plane inlier threshold, fraction of the scene distance
  plane_prior_step: 0.05           # first relative focal step of the probe BAs
  plane_prior_max_iter: 4          # probe rounds
  plane_prior_work: 0.2            # work budget of each probe BA (million residual rows x LM iterations; 0 = none)
  plane_prior_probe_obs_per_span: 3  # trajectory observations per camera and knot span in the probe BAs (the final BA uses max_obs_per_span)
  plane_prior_max_residual_deg: 2.0  # relation still violated by more after the search: unreliable
  plane_prior_max_change: 0.4      # the focal search goes at most this far (log-relative) from the BA's focal
  plane_prior_stop_change: 0.6     # ... and stops at once (prior not met) when its probes predict a minimiser beyond this
  plane_prior_max_sigma_rel: 0.05  # focal 1-sigma after the search above this: unreliable (the prior is not decisive)
  plane_prior_min_cost_rise: 0.01  # the BA cost rises less than this (of itself) over +-10 % focal: a flat valley (focal unobservable from reprojections; unreliable without a relation)
  plane_prior_min_aspect: 0.2      # trajectories whose spread across their line is below this fraction of the spread along it are collinear: no trajectory plane
