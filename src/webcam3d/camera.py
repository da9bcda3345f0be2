"""Camera model: one-parameter division distortion (COLMAP SIMPLE_DIVISION) and poses.

Conventions (DESIGN.md):
- pixels: u, v with the origin at the top-left pixel corner as in COLMAP (pixel centre of
  pixel (0, 0) is (0.5, 0.5)).
- distortion: x_u = x_d / (1 + k * r_d^2) with x_d = (u - cx) / f (focal-normalised).
- poses: cam_from_world, X_cam = R @ X_world + t; quaternions are w, x, y, z.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from webcam3d.geometry import (  # noqa: F401  (the camera model's distortion and epipolar tools)
    apply_homography,
    distort_normalized,
    sampson_distance,
    skew,
    transfer_error,
    undistort_normalized,
)

Array = np.ndarray


@dataclass(frozen=True)
class Intrinsics:
    """SIMPLE_DIVISION intrinsics: focal f (px), principal point (cx, cy) (px), k."""

    width: int
    height: int
    f: float
    cx: float
    cy: float
    k: float = 0.0

    @classmethod
    def centred(cls, width: int, height: int, f: float, k: float = 0.0) -> "Intrinsics":
        return cls(width, height, float(f), width / 2.0, height / 2.0, float(k))

    @property
    def params(self) -> list[float]:
        """COLMAP SIMPLE_DIVISION parameter order: f, cx, cy, k."""
        return [self.f, self.cx, self.cy, self.k]

    @property
    def K(self) -> Array:
        return np.array([[self.f, 0, self.cx], [0, self.f, self.cy], [0, 0, 1.0]])

    def pixels_to_normalized(self, uv: Array) -> Array:
        """Distorted pixels [N x 2] -> undistorted focal-normalised coordinates [N x 2]."""
        xd = (np.asarray(uv, float) - [self.cx, self.cy]) / self.f
        return undistort_normalized(xd, self.k)

    def normalized_to_pixels(self, xu: Array) -> Array:
        """Undistorted focal-normalised coordinates [N x 2] -> distorted pixels [N x 2]."""
        return distort_normalized(np.asarray(xu, float), self.k) * self.f + [self.cx, self.cy]

    def undistort_pixels(self, uv: Array) -> Array:
        """Distorted pixels -> pixels of the pinhole camera with the same f, cx, cy."""
        return self.pixels_to_normalized(uv) * self.f + [self.cx, self.cy]

    def rays(self, uv: Array) -> Array:
        """Unit viewing rays [N x 3] in the camera frame for distorted pixels [N x 2]."""
        xu = self.pixels_to_normalized(uv)
        r = np.column_stack([xu, np.ones(len(xu))])
        return r / np.linalg.norm(r, axis=1, keepdims=True)

    def max_valid_radius(self) -> float:
        """Largest distorted normalised radius for which the model is monotonic (inf if k<=0)."""
        return np.inf if self.k <= 0 else 1.0 / np.sqrt(self.k)


@dataclass(frozen=True)
class Pose:
    """cam_from_world rigid transform: X_cam = R @ X_world + t."""

    R: Array = field(default_factory=lambda: np.eye(3))
    t: Array = field(default_factory=lambda: np.zeros(3))

    @classmethod
    def from_quat_wxyz(cls, q: Array, t: Array) -> "Pose":
        q = np.asarray(q, float)
        R = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
        return cls(R, np.asarray(t, float))

    @classmethod
    def look_at(cls, centre: Array, target: Array, up: Array = (0.0, 0.0, 1.0), roll_deg: float = 0.0) -> "Pose":
        """Camera at `centre` looking at `target`; image y axis points along -up (z-up world)."""
        centre, target, up = (np.asarray(a, float) for a in (centre, target, up))
        z = target - centre
        z /= np.linalg.norm(z)
        x = np.cross(z, up)
        if np.linalg.norm(x) < 1e-9:
            raise ValueError("look_at: viewing direction is parallel to up")
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        R = np.stack([x, y, z])
        if roll_deg:
            R = Rotation.from_euler("z", roll_deg, degrees=True).as_matrix() @ R
        return cls(R, -R @ centre)

    @property
    def quat_wxyz(self) -> Array:
        x, y, z, w = Rotation.from_matrix(self.R).as_quat()
        q = np.array([w, x, y, z])
        return q if w >= 0 else -q

    @property
    def centre(self) -> Array:
        return -self.R.T @ self.t

    def transform(self, X: Array) -> Array:
        """World points [N x 3] -> camera frame [N x 3]."""
        return np.asarray(X, float) @ self.R.T + self.t

    def inverse(self) -> "Pose":
        return Pose(self.R.T, -self.R.T @ self.t)

    def compose(self, other: "Pose") -> "Pose":
        """self ∘ other: if self is a_from_b and other is b_from_c, returns a_from_c."""
        return Pose(self.R @ other.R, self.R @ other.t + self.t)


@dataclass(frozen=True)
class Camera:
    name: str
    intrinsics: Intrinsics
    pose: Pose

    def project(self, X: Array) -> tuple[Array, Array]:
        """World points [N x 3] -> (distorted pixels [N x 2], depth [N]). NaN where not imaged."""
        Xc = self.pose.transform(np.atleast_2d(X))
        z = Xc[:, 2]
        with np.errstate(invalid="ignore", divide="ignore"):
            xu = Xc[:, :2] / z[:, None]
        uv = self.intrinsics.normalized_to_pixels(xu)
        uv[z <= 1e-9] = np.nan
        return uv, z

    def in_image(self, uv: Array, margin: float = 0.0) -> Array:
        w, h = self.intrinsics.width, self.intrinsics.height
        return (
            np.isfinite(uv).all(axis=1)
            & (uv[:, 0] >= margin)
            & (uv[:, 0] <= w - margin)
            & (uv[:, 1] >= margin)
            & (uv[:, 1] <= h - margin)
        )


def fundamental_from_cameras(a: Camera, b: Camera) -> Array:
    """F with x_b^T F x_a = 0 for undistorted pinhole pixels of a and b."""
    b_from_a = b.pose.compose(a.pose.inverse())
    E = skew(b_from_a.t) @ b_from_a.R
    F = np.linalg.inv(b.intrinsics.K).T @ E @ np.linalg.inv(a.intrinsics.K)
    return F / np.linalg.norm(F)


def ray_angle_error_deg(est: Intrinsics, true: Intrinsics, grid: int = 32) -> float:
    """Mean angle (deg) between viewing rays of two intrinsics over a pixel grid of the image."""
    u = np.linspace(0.5, true.width - 0.5, grid)
    v = np.linspace(0.5, true.height - 0.5, grid)
    uv = np.stack(np.meshgrid(u, v), -1).reshape(-1, 2)
    ra, rb = est.rays(uv), true.rays(uv)
    ok = np.isfinite(ra).all(1) & np.isfinite(rb).all(1)
    ang = np.arctan2(np.linalg.norm(np.cross(ra[ok], rb[ok]), axis=1), np.sum(ra[ok] * rb[ok], axis=1))
    return float(np.degrees(ang).mean()) if ok.any() else float("nan")
