"""In-memory description of a reconstruction problem and of its (partial) solution.

Cameras are indexed 0..C-1 in `Problem.cams`. Observations are distorted pixels.
Static observations: (point_id, cam, u, v) rows of multi-view tracks. Dynamic observations:
(object_id, cam, frame, u, v) rows of 2D trajectories whose objects are associated across
cameras (same object_id = same physical object). Time of frame j in camera i on the reference
clock: t = alpha_i * j + beta_i (s).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from webcam3d.camera import Intrinsics, Pose
from webcam3d.recon.spline import Spline

Array = np.ndarray


@dataclass
class CameraInit:
    name: str
    intrinsics: Intrinsics
    fps: float
    alpha: float
    beta: float
    prior: str = "weak"  # "weak" (optimise around the initial value) or "fixed"
    f_sigma_rel: float | None = None  # the calibration's relative focal 1-sigma, if it reports one


@dataclass
class StaticObs:
    point_id: Array  # [M] int
    cam: Array  # [M] int
    uv: Array  # [M x 2]

    @classmethod
    def empty(cls) -> "StaticObs":
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2)))

    def __len__(self) -> int:
        return len(self.point_id)

    def subset(self, mask: Array) -> "StaticObs":
        return StaticObs(self.point_id[mask], self.cam[mask], self.uv[mask])


@dataclass
class DynamicObs:
    object_id: Array  # [M] int
    cam: Array  # [M] int
    frame: Array  # [M] float
    uv: Array  # [M x 2]

    @classmethod
    def empty(cls) -> "DynamicObs":
        return cls(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0), np.zeros((0, 2)))

    def __len__(self) -> int:
        return len(self.object_id)

    def subset(self, mask: Array) -> "DynamicObs":
        return DynamicObs(self.object_id[mask], self.cam[mask], self.frame[mask], self.uv[mask])


@dataclass
class Problem:
    cams: list[CameraInit]
    ref: int
    static: StaticObs = field(default_factory=StaticObs.empty)
    dynamic: DynamicObs = field(default_factory=DynamicObs.empty)

    @property
    def names(self) -> list[str]:
        return [c.name for c in self.cams]


@dataclass
class State:
    """A (partial) reconstruction: registered cameras and the structure seen by them."""

    poses: dict[int, Pose] = field(default_factory=dict)
    intr: dict[int, Array] = field(default_factory=dict)  # [f, cx, cy, k]
    sync: dict[int, tuple[float, float]] = field(default_factory=dict)  # alpha, beta
    points: dict[int, Array] = field(default_factory=dict)  # point_id -> [3]
    splines: dict[int, Spline] = field(default_factory=dict)  # spline id -> Spline
    spline_object: dict[int, int] = field(default_factory=dict)  # spline id -> object id
    static_inlier: Array | None = None  # [M] bool over Problem.static rows
    dynamic_inlier: Array | None = None  # [M] bool over Problem.dynamic rows
    covariances: dict[str, Array] = field(default_factory=dict)

    def times(self, dyn: DynamicObs) -> Array:
        """Reference-clock times of dynamic observations (NaN for unregistered cameras)."""
        t = np.full(len(dyn), np.nan)
        for c, (a, b) in self.sync.items():
            m = dyn.cam == c
            t[m] = a * dyn.frame[m] + b
        return t
