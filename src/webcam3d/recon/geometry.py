"""Multi-view geometry helpers: undistortion, DLT triangulation, essential-matrix
initialisation, PnP registration and interpolation of 2D tracks at given times."""

from __future__ import annotations

import cv2
import numpy as np

from webcam3d.camera import Pose
from webcam3d.geometry import sampson_distance, skew, undistort_normalized
from webcam3d.recon.factors import project

Array = np.ndarray

ESTIMATORS = {"ransac": cv2.RANSAC, "magsac": cv2.USAC_MAGSAC}


def to_normalized(intr: Array, uv: Array) -> Array:
    """Distorted pixels [N x 2] -> undistorted focal-normalised coordinates [N x 2]."""
    f, cx, cy, k = intr
    return undistort_normalized((np.asarray(uv, float) - [cx, cy]) / f, k)


def triangulate(group: Array, R: Array, t: Array, xu: Array, ngroups: int | None = None) -> tuple[Array, Array]:
    """Linear (DLT) triangulation of many points, each from its own set of views.

    group [M] point index of each view (0..G-1), R [M x 3 x 3], t [M x 3] cam_from_world of
    the camera of each view, xu [M x 2] undistorted normalised coordinates.
    Returns X [G x 3] (NaN where fewer than two views) and the view count [G].
    """
    group = np.asarray(group, np.int64)
    G = int(group.max()) + 1 if ngroups is None and len(group) else int(ngroups or 0)
    P = np.concatenate([R, t[:, :, None]], axis=2)  # [M x 3 x 4]
    r1 = xu[:, 0:1] * P[:, 2] - P[:, 0]
    r2 = xu[:, 1:2] * P[:, 2] - P[:, 1]
    r1 /= np.linalg.norm(r1, axis=1, keepdims=True)
    r2 /= np.linalg.norm(r2, axis=1, keepdims=True)
    AtA = np.zeros((G, 4, 4))
    np.add.at(AtA, group, r1[:, :, None] * r1[:, None, :] + r2[:, :, None] * r2[:, None, :])
    count = np.bincount(group, minlength=G)
    X = np.full((G, 3), np.nan)
    ok = count >= 2
    if ok.any():
        _, V = np.linalg.eigh(AtA[ok])
        h = V[:, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            X[ok] = h[:, :3] / h[:, 3:4]
    return X, count


def reprojection_errors(R: Array, t: Array, intr: Array, X: Array, uv: Array) -> tuple[Array, Array]:
    """Pixel error [N] and depth [N] of world points X [N x 3] observed at uv [N x 2]."""
    depth = X @ R[2] + t[2]
    err = np.linalg.norm(project(R, t, intr, X) - uv, axis=1)
    return np.where(depth > 0, err, np.inf), depth


def sampson_normalized(pose: Pose, xa: Array, xb: Array) -> Array:
    """|Sampson distance| [N] (normalised units) of correspondences xa, xb [N x 2] to the
    essential matrix [t]x R of b_from_a `pose`."""
    return sampson_distance(skew(pose.t) @ pose.R, xa, xb)


def two_view_depths(pose: Pose, xa: Array, xb: Array) -> tuple[Array, Array]:
    """Depths [N] in camera a (at the origin) and in camera b (b_from_a `pose`) of the DLT
    triangulation of each correspondence (undistorted normalised xa, xb [N x 2])."""
    n = len(xa)
    R = np.concatenate([np.repeat(np.eye(3)[None], n, 0), np.repeat(pose.R[None], n, 0)])
    t = np.concatenate([np.zeros((n, 3)), np.repeat(np.asarray(pose.t, float)[None], n, 0)])
    group = np.concatenate([np.arange(n), np.arange(n)])
    X, _ = triangulate(group, R, t, np.concatenate([xa, xb]), n)
    return X[:, 2], X @ pose.R[2] + pose.t[2]


def cheirality_fraction(pose: Pose, xa: Array, xb: Array) -> float:
    """Fraction of correspondences triangulated in front of both cameras (NaN if none)."""
    if not len(xa):
        return float("nan")
    za, zb = two_view_depths(pose, xa, xb)
    return float(np.mean((za > 0) & (zb > 0)))


def _refine_relative(pose: Pose, xa: Array, xb: Array, scale: float, max_nfev: int = 60) -> Pose:
    """Robust least-squares refinement of b_from_a (|t| = 1) on the Sampson distance."""
    from scipy.optimize import least_squares
    from scipy.spatial.transform import Rotation

    def make(p):
        t = pose.t + p[3:]
        return Pose(Rotation.from_rotvec(p[:3]).as_matrix() @ pose.R, t / np.linalg.norm(t))

    def fun(p):
        return np.nan_to_num(sampson_normalized(make(p), xa, xb), nan=1.0) * scale

    r = least_squares(fun, np.zeros(6), loss="huber", f_scale=2.0, max_nfev=max_nfev, x_scale=1.0)
    return make(r.x)


def _same_pose(a: Pose, b: Pose, deg: float) -> bool:
    ang = np.degrees(np.arccos(np.clip((np.trace(a.R.T @ b.R) - 1) / 2, -1, 1)))
    return ang < deg and float(a.t @ b.t) > np.cos(np.radians(deg))


def pure_rotation_fraction(xa: Array, xb: Array, thr: float) -> float:
    """Fraction of normalised correspondences [N x 2] that the best rotation x_b ~ R x_a
    (no translation: zero parallax) maps within thr of each other. R from the rays by
    Kabsch, refit once on its own inliers."""
    ra = np.c_[xa, np.ones(len(xa))]
    rb = np.c_[xb, np.ones(len(xb))]
    ra /= np.linalg.norm(ra, axis=1, keepdims=True)
    rb /= np.linalg.norm(rb, axis=1, keepdims=True)
    keep = np.ones(len(xa), bool)
    for _ in range(2):
        U, _, Vt = np.linalg.svd(rb[keep].T @ ra[keep])
        R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
        p = ra @ R.T
        err = np.linalg.norm(p[:, :2] / p[:, 2:3] - xb, axis=1)
        keep = (err < thr) & (p[:, 2] > 0)
        if keep.sum() < 3:
            return float(keep.mean())
    return float(keep.mean())


def relative_pose_candidates(xa: Array, xb: Array, thr: float, estimator: str = "magsac", seed: int = 0,
                             max_refine: int = 2000) -> tuple[list[dict], Array]:
    """All distinct b_from_a hypotheses that explain the correspondences, with their fit and
    cheirality, and the RANSAC inlier mask [N] of the essential matrix.

    Starts: the two rotations of the RANSAC essential matrix, each also with camera b
    turned by 180 degrees about each of its own axes (when the points lie near one plane
    through both centres, e.g. ships on the sea seen from near water level, a second,
    mirror-image pose fits the epipolar geometry as well as the true one and is not among
    the decompositions of the essential matrix RANSAC returns), and the decompositions of the
    homography when most points fit one (points near a plane). Each start is refined on the
    Sampson distance and kept with both signs of t; duplicates are merged. Returns candidates sorted best first, each
    {pose, sampson_median (normalised), cheirality (fraction in front of both cameras),
    inliers (count within thr)}.
    """
    if len(xa) < 8:
        raise ValueError(f"relative_pose: {len(xa)} correspondences, need at least 8")
    cv2.setRNGSeed(seed)
    rot = pure_rotation_fraction(xa, xb, thr)
    if rot > 0.9:
        raise ValueError(f"relative_pose: no parallax: one rotation about the camera centre explains {rot:.0%} "
                         "of the correspondences (identical or purely rotated views)")
    try:
        E, mask = cv2.findEssentialMat(xa, xb, np.eye(3), method=ESTIMATORS[estimator], prob=0.9999, threshold=thr)
    except cv2.error as exc:  # degenerate input, e.g. zero parallax: the five-point polynomial vanishes
        raise ValueError(f"relative_pose: degenerate correspondences (no parallax?): {exc.err}") from exc
    if E is None or mask is None:
        raise ValueError("relative_pose: no essential matrix found")
    inl = mask.ravel() > 0
    if inl.sum() < 8:
        raise ValueError(f"relative_pose: only {int(inl.sum())} essential-matrix inliers")
    ia, ib = xa[inl], xb[inl]
    rng = np.random.default_rng(seed)
    sub = rng.choice(len(ia), min(max_refine, len(ia)), replace=False)
    flips = [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])]
    starts = []
    R1, R2, t = cv2.decomposeEssentialMat(E[:3])
    for R in (R1, R2):
        for Fl in flips:
            starts.append(Pose(Fl @ R, t.ravel() / np.linalg.norm(t)))
    # points near one plane (pedestrians and cars on the ground): the plane's homography has
    # two physically valid decompositions, and the essential matrix RANSAC returns may be
    # near either; start from every decomposition too
    H, hmask = cv2.findHomography(ia, ib, cv2.RANSAC, thr)
    if H is not None and hmask is not None and hmask.sum() >= 0.5 * len(ia):
        _, Rs, ts, _ = cv2.decomposeHomographyMat(H, np.eye(3))
        for R, t_h in zip(Rs, ts):
            if np.linalg.norm(t_h) > 1e-9:
                starts.append(Pose(R, t_h.ravel() / np.linalg.norm(t_h)))
    cands: list[dict] = []
    for start in starts:
        refined = _refine_relative(start, ia[sub], ib[sub], 1.0 / thr)
        d = sampson_normalized(refined, ia, ib)
        # the Sampson distance does not see the sign of t: keep both
        for pose in (refined, Pose(refined.R, -refined.t)):
            if any(_same_pose(pose, c["pose"], 1.0) for c in cands):
                continue
            cands.append({"pose": pose, "sampson_median": float(np.nanmedian(d)),
                          "cheirality": cheirality_fraction(pose, ia, ib), "inliers": int(np.sum(d < thr))})
    cands.sort(key=lambda c: (-c["cheirality"], c["sampson_median"]))
    return cands, inl


def choose_relative_pose(cands: list[dict], fit_tol: float = 1.25, cheirality_margin: float = 0.05,
                         distinct_deg: float = 5.0) -> tuple[dict, dict | None]:
    """(chosen candidate, rival or None). Among candidates whose Sampson median is within
    fit_tol x the best one, take the one with most points in front of both cameras; a rival is
    a distinct pose (> distinct_deg apart) that fits as well and has as many points in front
    (within cheirality_margin): then the two-view geometry is ambiguous."""
    best_fit = min(c["sampson_median"] for c in cands)
    viable = [c for c in cands if c["sampson_median"] <= fit_tol * best_fit + 1e-12]
    viable.sort(key=lambda c: (-c["cheirality"], c["sampson_median"]))
    chosen = viable[0]
    rival = next((c for c in viable[1:] if not _same_pose(c["pose"], chosen["pose"], distinct_deg)
                  and c["cheirality"] >= chosen["cheirality"] - cheirality_margin), None)
    return chosen, rival


def pnp(X: Array, xu: Array, thr: float, seed: int = 0) -> tuple[Pose, Array] | None:
    """cam_from_world from 3D points [N x 3] and undistorted normalised coordinates [N x 2]."""
    if len(X) < 6:
        return None
    cv2.setRNGSeed(seed)
    ok, rvec, tvec, inl = cv2.solvePnPRansac(
        X.astype(np.float64), xu.astype(np.float64), np.eye(3), None,
        iterationsCount=2000, reprojectionError=thr, confidence=0.9999, flags=cv2.SOLVEPNP_SQPNP)
    if not ok or inl is None or len(inl) < 6:
        return None
    idx = inl.ravel()
    rvec, tvec = cv2.solvePnPRefineLM(X[idx], xu[idx], np.eye(3), None, rvec, tvec)
    R, _ = cv2.Rodrigues(rvec)
    pose = Pose(R, tvec.ravel())
    Xc = pose.transform(X)
    with np.errstate(divide="ignore", invalid="ignore"):
        err = np.linalg.norm(Xc[:, :2] / Xc[:, 2:3] - xu, axis=1)
    mask = (Xc[:, 2] > 0) & (err < thr)
    return pose, mask


def interpolate_track(frames: Array, uv: Array, query: Array, max_gap: float) -> Array:
    """Linear interpolation of a 2D track (sorted frames [N], uv [N x 2]) at query frames [Q].

    NaN where the query lies outside the track or between samples more than max_gap frames
    apart.
    """
    out = np.full((len(query), 2), np.nan)
    if len(frames) == 0:
        return out
    i = np.searchsorted(frames, query, side="right")
    ok = (i > 0) & (i < len(frames))
    exact = np.isin(query, frames)
    i0 = np.clip(i - 1, 0, len(frames) - 1)
    i1 = np.clip(i, 0, len(frames) - 1)
    gap = frames[i1] - frames[i0]
    ok &= gap <= max_gap
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(gap > 0, (query - frames[i0]) / gap, 0.0)
    val = uv[i0] * (1 - w[:, None]) + uv[i1] * w[:, None]
    out[ok] = val[ok]
    # queries exactly on the last sample
    if exact.any():
        j = np.searchsorted(frames, query[exact])
        out[np.flatnonzero(exact)] = uv[j]
    return out
