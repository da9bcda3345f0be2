"""Reconstruction: one GTSAM factor graph per dataset and variant `{init}-{estimator}-{setting}`.

Modules: `spline` (uniform cubic B-splines), `factors` (vectorised GTSAM CustomFactors with
analytic Jacobians and per-observation robust residuals), `batch` (all reprojection
residuals and Jacobians of a graph in a few numpy passes; the factors copy their slice),
`geometry` (undistortion, DLT, essential matrix, PnP, track interpolation), `problem`
(inputs and state), `ba` (graph building: one factor per static point and per camera and pair
of knot spans; Levenberg-Marquardt with cameras eliminated last; outlier rejection, marginals), `sfm` (incremental reconstruction),
`planes` and `family` (the ground-plane prior that fixes the focal of near-degenerate
pairs: the trajectory plane parallel or perpendicular to the dominant static planes, searched
along the family of equally fitting reconstructions; `sfm.plane_prior`),
`evaluate` (e_cp, e_traj, ground-truth errors), `output` (tables, COLMAP description),
`inputs` (reading the upstream stages' files), `main` (rule entry points).

Settings (DESIGN.md): SO static only; DO dynamic only (sync optimised); SD_un static + dynamic
with sync fixed; SD_sc static + dynamic with sync optimised.
"""
