"""Multi-view geometry helpers: undistortion, DLT triangulation, essential-matrix
initialisation, PnP registration and interpolation of 2D tracks at given times."""

from __future__ import annotations

import cv2
import numpy as np

from webcam3d.camera import Pose, undistort_normalized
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


def relative_pose(xa: Array, xb: Array, thr: float, estimator: str = "magsac", seed: int = 0) -> tuple[Pose, Array]:
    """b_from_a from undistorted normalised correspondences [N x 2] (|t| = 1) and inlier mask.

    thr: inlier threshold in normalised units (pixels / focal).
    """
    if len(xa) < 8:
        raise ValueError(f"relative_pose: {len(xa)} correspondences, need at least 8")
    cv2.setRNGSeed(seed)
    try:
        E, mask = cv2.findEssentialMat(xa, xb, np.eye(3), method=ESTIMATORS[estimator], prob=0.9999, threshold=thr)
    except cv2.error as exc:  # degenerate input, e.g. zero parallax: the five-point polynomial vanishes
        raise ValueError(f"relative_pose: degenerate correspondences (no parallax?): {exc.err}") from exc
    if E is None or mask is None:
        raise ValueError("relative_pose: no essential matrix found")
    E = E[:3]
    _, R, t, mask2 = cv2.recoverPose(E, xa, xb, np.eye(3), mask=mask.copy())
    inl = mask2.ravel() > 0
    return Pose(R, t.ravel() / np.linalg.norm(t)), inl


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
