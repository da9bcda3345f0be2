"""Self-calibration: single view (lines, vanishing points) and two views (F + two division distortions).

- `stage`: the rules' entry points (file in, file out); `options`: TwoViewConf, SingleViewConf;
  `coords`: the scaled image coordinates and division model both use.
- two views: `two_view` (calibrate_two_view), `solver` (12-point F + two distortions, Sampson
  error), `robust` (LO-RANSAC, bootstrap), `refine` (rank-2 F and distortions), `pair_distortion`
  (distortions from a homography or from lines), `focal` (focal lengths from F), `anchored`
  (one known focal).
- single view: `single_view` (calibrate_single_view), `arcs` (line arcs), `arc_distortion`
  (division parameter from arcs), `vanishing` (vanishing points, focal length).
- `posedness`: ground-truth conditioning of focal-from-F.
"""
