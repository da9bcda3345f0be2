"""Reconstruction: one GTSAM factor graph per dataset and variant `{init}-{estimator}-{setting}`.

Modules: `spline` (uniform cubic B-splines), `factors` (vectorised GTSAM CustomFactors with
analytic Jacobians and per-observation robust residuals), `batch` (all reprojection
residuals and Jacobians of a graph in a few numpy passes; the factors copy their slice),
`geometry` (undistortion, DLT, essential matrix, PnP, track interpolation), `problem`
(inputs and state), `graph` (BA options and graph building: one factor per static point and
per camera and pair of knot spans), `lm` (Levenberg-Marquardt with cameras eliminated last;
`solve`: its numpy normal equations), `ba` (one optimisation, residuals, outlier rejection),
`marginals` (marginal covariances, relative pose sigmas), `options` (ReconOptions, settings),
`tracks` (two-view correspondences), `structure` (triangulation, spline fits), `sfm`
(incremental reconstruction), `planes`, `family` and `focal_search` (the ground-plane prior
that fixes the focal of near-degenerate pairs: the trajectory plane parallel or perpendicular
to the dominant static planes, searched along the family of equally fitting reconstructions),
`metrics` (e_cp, e_traj and the sanity checks; ground-truth errors are in
webcam3d.evaluation.reconstruction), `output` (tables, COLMAP description), `inputs`
(reading the upstream stages' files), `main` (rule entry points).

Settings (DESIGN.md): SO static only; DO dynamic only (sync optimised); SD_un static + dynamic
with sync fixed; SD_sc static + dynamic with sync optimised.
"""
