"""Twin specifications: frozen dataclasses holding every number a synthetic twin uses.

World frame: metres, z up, ground at z = 0 (water surfaces usually a little below).
`dataclasses.asdict(spec)` is JSON-able (tuples become lists), so a workflow rule can pass a
spec as a parameter and rerun when it changes; `spec_from_dict` turns that back into a spec.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field

Vec2 = tuple[float, float]
Vec3 = tuple[float, float, float]

CAMERA_NAME = re.compile(r"^[A-Za-z0-9-]+$")
MATERIALS = ("paving", "asphalt", "grass", "sand", "water", "facade", "billboard", "roof", "concrete", "field")
KINDS = ("pedestrian", "car", "bike", "ship", "plane", "jet", "marker")


@dataclass(frozen=True)
class CameraSpec:
    """One static camera: intrinsics (px), pose from centre/target (world m), clock."""

    name: str
    width: int
    height: int
    f: float
    k: float
    centre: Vec3
    target: Vec3
    fps: float
    t0: float = 0.0
    """World time (s) of frame 0."""
    roll_deg: float = 0.0
    pp_offset: Vec2 = (0.0, 0.0)
    """Principal point offset from the image centre (px)."""


@dataclass(frozen=True)
class Surface:
    """A textured planar rectangle origin + a*edge_u + b*edge_v, a, b in [0, 1].

    Texture coordinates (s, q) are metres along edge_u and edge_v, so every texture is a
    function of the 3D surface point (view-consistent). For facades edge_u is horizontal and
    edge_v points up.
    """

    origin: Vec3
    edge_u: Vec3
    edge_v: Vec3
    material: str
    rgb: Vec3
    contrast: float = 0.25
    """Amplitude of the multi-scale noise (relative brightness)."""
    noise_scale: float = 4.0
    """Largest noise wavelength (m); octaves halve it."""
    cell: Vec2 = (0.0, 0.0)
    """Paving/block cell size, or window spacing (u, v) of a facade (m)."""
    window: Vec2 = (0.0, 0.0)
    """Window width and height on a facade (m)."""
    window_rgb: Vec3 = (0.12, 0.14, 0.17)
    jitter: float = 0.3
    """Per-cell brightness variation (0: perfectly repetitive cells/windows)."""


@dataclass(frozen=True)
class SkySpec:
    zenith_rgb: Vec3 = (0.35, 0.55, 0.85)
    horizon_rgb: Vec3 = (0.75, 0.82, 0.9)
    cloud_rgb: Vec3 = (0.95, 0.95, 0.97)
    cloud_height: float = 2000.0
    cloud_cover: float = 0.3
    """Fraction of the sky covered by clouds (0..1)."""
    cloud_scale: float = 3000.0
    """Largest cloud wavelength (m)."""
    haze_distance: float = 8000.0
    """Distance (m) over which contrast drops by e (extinction length)."""
    haze_rgb: Vec3 = (0.78, 0.82, 0.88)
    sun: Vec3 = (0.4, -0.5, 0.75)
    """Direction towards the sun (normalised on use)."""
    ambient: float = 0.55


@dataclass(frozen=True)
class ObjectGroup:
    """`count` objects of one kind moving along a lane from `start` to `end` (world m).

    Each object gets a lateral offset in [-spread, spread] (horizontal, across the lane), a
    vertical offset in [0, z_spread], a speed in `speed` (m/s), a smooth sinusoidal lateral
    wiggle of amplitude up to `wiggle` (m) with period in `wiggle_period` (s), and a size
    factor in `size`. It passes the lane fraction `mid` (uniform in the range) at a time
    uniform in the cameras' common time span. Paths are C-infinity smooth.
    """

    kind: str
    count: int
    start: Vec3
    end: Vec3
    speed: Vec2
    spread: float = 0.0
    z_spread: float = 0.0
    wiggle: float = 0.0
    wiggle_period: Vec2 = (20.0, 60.0)
    size: Vec2 = (0.9, 1.1)
    mid: Vec2 = (0.4, 0.6)
    both_ways: bool = True


@dataclass(frozen=True)
class TwinSpec:
    name: str
    description: str
    cameras: tuple[CameraSpec, ...]
    surfaces: tuple[Surface, ...]
    objects: tuple[ObjectGroup, ...]
    sky: SkySpec = field(default_factory=SkySpec)
    duration: float = 90.0
    """Seconds of video per camera."""
    scale: float = 1.0
    """Resolution scale applied to every camera (width, height, f, principal point)."""
    supersample: int = 2
    """Static and object renders use supersample^2 rays per pixel."""
    noise_sigma: float = 1.5
    """Sensor read noise (DN) ..."""
    noise_gain: float = 0.04
    """... plus shot noise: variance += gain * intensity (DN)."""
    min_objects_both: int = 20
    """Objects that must be visible in both cameras at a common time (namesake's count)."""
    control_points: int = 20
    min_object_px: float = 3.0
    """An object counts as visible when its apparent size is at least this (px)."""
    objects_dt: float = 0.02
    """Ground-truth object samples: every frame time of every camera plus this grid (s)."""


def camera_names(spec: TwinSpec) -> list[str]:
    return [c.name for c in spec.cameras]


def scaled_camera(c: CameraSpec, scale: float) -> CameraSpec:
    if scale == 1.0:
        return c
    w, h = max(8, round(c.width * scale)), max(8, round(c.height * scale))
    return dataclasses.replace(
        c,
        width=w,
        height=h,
        f=c.f * w / c.width,
        pp_offset=(c.pp_offset[0] * w / c.width, c.pp_offset[1] * h / c.height),
    )


def validate_spec(spec: TwinSpec) -> TwinSpec:
    """Raise ValueError naming the twin and the field when a spec is inconsistent."""
    where = f"twin {spec.name!r}"
    if not spec.cameras or len(spec.cameras) < 2:
        raise ValueError(f"{where}: needs at least two cameras")
    names = camera_names(spec)
    if len(set(names)) != len(names):
        raise ValueError(f"{where}: duplicate camera names {names}")
    for c in spec.cameras:
        cw = f"{where}, camera {c.name!r}"
        if not isinstance(c.name, str) or not CAMERA_NAME.match(c.name):
            raise ValueError(f"{cw}: bad camera name (must match {CAMERA_NAME.pattern})")
        if int(c.width) < 8 or int(c.height) < 8:
            raise ValueError(f"{cw}: width/height must be >= 8 px, got {c.width}x{c.height}")
        if not (c.f > 0 and math.isfinite(c.f)):
            raise ValueError(f"{cw}: focal length f must be positive, got {c.f}")
        if not (c.fps > 0 and math.isfinite(c.fps)):
            raise ValueError(f"{cw}: fps must be positive, got {c.fps}")
        if not math.isfinite(c.t0):
            raise ValueError(f"{cw}: t0 must be finite")
        # division model must stay monotonic and finite over the image (corner radius)
        hw, hh = c.width / 2 + abs(c.pp_offset[0]), c.height / 2 + abs(c.pp_offset[1])
        r2 = (hw**2 + hh**2) / c.f**2
        if c.k < 0 and 1 + c.k * r2 < 0.2:
            raise ValueError(f"{cw}: distortion k={c.k} too strong (1 + k r^2 = {1 + c.k * r2:.2f} < 0.2 at the corner)")
        if c.k > 0 and c.k * r2 > 0.8:
            raise ValueError(f"{cw}: distortion k={c.k} makes the division model non-monotonic in the image")
        if sum((a - b) ** 2 for a, b in zip(c.centre, c.target)) < 1e-6:
            raise ValueError(f"{cw}: centre and target coincide")
    if not spec.surfaces:
        raise ValueError(f"{where}: no surfaces")
    for i, s in enumerate(spec.surfaces):
        if s.material not in MATERIALS:
            raise ValueError(f"{where}, surface {i}: unknown material {s.material!r} (one of {MATERIALS})")
        cross = (
            s.edge_u[1] * s.edge_v[2] - s.edge_u[2] * s.edge_v[1],
            s.edge_u[2] * s.edge_v[0] - s.edge_u[0] * s.edge_v[2],
            s.edge_u[0] * s.edge_v[1] - s.edge_u[1] * s.edge_v[0],
        )
        if sum(v * v for v in cross) < 1e-9:
            raise ValueError(f"{where}, surface {i}: degenerate edges")
        if s.material in ("facade", "billboard", "paving", "concrete") and min(s.cell) <= 0:
            raise ValueError(f"{where}, surface {i}: material {s.material} needs a positive cell size")
    for i, g in enumerate(spec.objects):
        gw = f"{where}, object group {i}"
        if g.kind not in KINDS:
            raise ValueError(f"{gw}: unknown kind {g.kind!r} (one of {KINDS})")
        if g.count < 0:
            raise ValueError(f"{gw}: negative count")
        if not (0 < g.speed[0] <= g.speed[1]) and g.kind != "marker":
            raise ValueError(f"{gw}: speed range must satisfy 0 < lo <= hi, got {g.speed}")
        if sum((a - b) ** 2 for a, b in zip(g.start, g.end)) < 1e-6 and g.kind != "marker":
            raise ValueError(f"{gw}: start and end coincide")
    if not (spec.duration > 0):
        raise ValueError(f"{where}: duration must be positive, got {spec.duration}")
    if not (spec.scale > 0):
        raise ValueError(f"{where}: scale must be positive, got {spec.scale}")
    if spec.supersample not in (1, 2, 3, 4):
        raise ValueError(f"{where}: supersample must be 1..4, got {spec.supersample}")
    return spec


def _build(cls, value):
    """Rebuild nested dataclasses from dicts/lists (inverse of dataclasses.asdict)."""
    if dataclasses.is_dataclass(cls) and isinstance(value, dict):
        hints = {f.name: f for f in dataclasses.fields(cls)}
        unknown = set(value) - set(hints)
        if unknown:
            raise ValueError(f"{cls.__name__}: unknown fields {sorted(unknown)}")
        kw = {}
        for name, v in value.items():
            kw[name] = _convert(cls, name, v)
        return cls(**kw)
    return value


_NESTED = {
    ("TwinSpec", "cameras"): CameraSpec,
    ("TwinSpec", "surfaces"): Surface,
    ("TwinSpec", "objects"): ObjectGroup,
    ("TwinSpec", "sky"): SkySpec,
}


def _convert(cls, name, v):
    inner = _NESTED.get((cls.__name__, name))
    if inner is not None:
        if isinstance(v, (list, tuple)):
            return tuple(_build(inner, x) if isinstance(x, dict) else x for x in v)
        return _build(inner, v) if isinstance(v, dict) else v
    if isinstance(v, list):
        return tuple(v)
    return v


def spec_from_dict(d: dict) -> TwinSpec:
    """TwinSpec from `dataclasses.asdict(spec)` (e.g. a JSON parameter)."""
    return validate_spec(_build(TwinSpec, dict(d)))


def box(
    x: float,
    y: float,
    width: float,
    depth: float,
    height: float,
    yaw_deg: float = 0.0,
    roof_rgb: Vec3 = (0.3, 0.28, 0.27),
    z: float = 0.0,
    **facade,
) -> tuple[Surface, ...]:
    """A building: four facades (material from `facade`, default "facade") and a flat roof.

    (x, y): centre of the footprint; width along the rotated x axis, depth along y.
    """
    c, s = math.cos(math.radians(yaw_deg)), math.sin(math.radians(yaw_deg))
    ex = (c * width, s * width, 0.0)
    ey = (-s * depth, c * depth, 0.0)
    p0 = (x - ex[0] / 2 - ey[0] / 2, y - ex[1] / 2 - ey[1] / 2, z)
    p1 = (p0[0] + ex[0], p0[1] + ex[1], z)
    p2 = (p1[0] + ey[0], p1[1] + ey[1], z)
    p3 = (p0[0] + ey[0], p0[1] + ey[1], z)
    up = (0.0, 0.0, height)
    facade = {"material": "facade", **facade}
    walls = []
    for a, b in ((p0, p1), (p1, p2), (p2, p3), (p3, p0)):
        walls.append(Surface(origin=a, edge_u=(b[0] - a[0], b[1] - a[1], 0.0), edge_v=up, **facade))
    roof = Surface(
        origin=(p0[0], p0[1], z + height), edge_u=ex, edge_v=ey, material="roof", rgb=roof_rgb, contrast=0.2, noise_scale=6.0
    )
    return tuple(walls) + (roof,)
