"""The nine twins of the paper's datasets (Table 1). World: metres, z up.

Each preset mirrors the traits that made its namesake easy or hard (see `description`).
Building rows use a fixed local generator so that their numbers are baked into the spec.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from webcam3d.synth.spec import CameraSpec, ObjectGroup, SkySpec, Surface, TwinSpec, box, validate_spec

WALLS = [(0.82, 0.76, 0.62), (0.78, 0.66, 0.52), (0.86, 0.82, 0.74), (0.7, 0.52, 0.42), (0.75, 0.72, 0.66), (0.62, 0.6, 0.58)]
MODERN = [(0.55, 0.6, 0.66), (0.42, 0.46, 0.5), (0.66, 0.64, 0.6), (0.35, 0.42, 0.5), (0.58, 0.52, 0.46), (0.75, 0.75, 0.72)]


def ground(x0, y0, x1, y1, z=0.0, material="paving", rgb=(0.55, 0.53, 0.5), **kw) -> Surface:
    return Surface(origin=(x0, y0, z), edge_u=(x1 - x0, 0.0, 0.0), edge_v=(0.0, y1 - y0, 0.0), material=material, rgb=rgb, **kw)


def wall_x(x0, x1, y, z0, z1, material="concrete", rgb=(0.5, 0.48, 0.45), **kw) -> Surface:
    """Vertical wall along x at y (e.g. a quay wall)."""
    return Surface(origin=(x0, y, z0), edge_u=(x1 - x0, 0.0, 0.0), edge_v=(0.0, 0.0, z1 - z0), material=material, rgb=rgb, **kw)


def row(seed, x0, x1, y, depth, heights, palette, yaw=0.0, gap=(0.0, 0.0), cell=(3.0, 3.4), window=(1.2, 1.8), jitter=0.3, widths=(12, 22), window_rgb=(0.12, 0.14, 0.17), contrast=0.2):
    """A row of box buildings along x from x0 to x1, fronts at y (facing -y when depth > 0)."""
    rng = np.random.default_rng(seed)
    out = []
    x = x0
    while x < x1:
        w = float(rng.uniform(*widths))
        w = min(w, x1 - x)
        if w < 4:
            break
        h = float(rng.uniform(*heights))
        d = float(depth * rng.uniform(0.8, 1.2))
        yy = y + abs(d) / 2 * np.sign(depth) + float(rng.uniform(-1, 1)) * gap[1]
        rgb = tuple(float(c) for c in np.asarray(palette[rng.integers(len(palette))]) * rng.uniform(0.9, 1.05))
        out += box(
            round(x + w / 2, 2), round(yy, 2), round(w, 2), round(abs(d), 2), round(h, 2), yaw,
            rgb=rgb, cell=cell, window=window, jitter=jitter, window_rgb=window_rgb, contrast=contrast, noise_scale=3.0,
        )
        x += w + float(rng.uniform(*gap)) if gap[0] or gap[1] else w
    return tuple(out)


def shift(surfaces: tuple[Surface, ...], dx: float, dy: float) -> tuple[Surface, ...]:
    import dataclasses

    return tuple(dataclasses.replace(f, origin=(f.origin[0] + dx, f.origin[1] + dy, f.origin[2])) for f in surfaces)


def rotate_about(surfaces: tuple[Surface, ...], deg: float, cx: float, cy: float) -> tuple[Surface, ...]:
    """Rotate surfaces about the vertical axis through (cx, cy)."""
    import dataclasses

    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))

    def rp(p):
        x, y = p[0] - cx, p[1] - cy
        return (round(float(cx + c * x - s * y), 3), round(float(cy + s * x + c * y), 3), p[2])

    def rv(v):
        return (round(float(c * v[0] - s * v[1]), 4), round(float(s * v[0] + c * v[1]), 4), v[2])

    return tuple(dataclasses.replace(f, origin=rp(f.origin), edge_u=rv(f.edge_u), edge_v=rv(f.edge_v)) for f in surfaces)


def _croatia() -> TwinSpec:
    surf = (
        ground(-70, -60, 70, 90, material="paving", rgb=(0.64, 0.6, 0.54), cell=(0.9, 0.9), jitter=0.22, contrast=0.18, noise_scale=6.0),
        ground(-4, -60, 4, 90, z=0.02, material="paving", rgb=(0.52, 0.5, 0.47), cell=(0.45, 1.8), jitter=0.15, contrast=0.15),
    )
    rep = dict(cell=(3.0, 3.3), window=(1.1, 1.9), jitter=0.04, window_rgb=(0.18, 0.2, 0.22))
    back = row(11, -62, 62, 52, 14, (13, 19), WALLS, **rep)
    # side rows: built along x at y = 0, turned to run along y, moved out to x = -/+ 42
    west = shift(rotate_about(row(12, -40, 50, 0, 12, (11, 16), WALLS, **rep), 90, 0, 0), -42, 0)
    east = shift(rotate_about(row(13, -50, 40, 0, 12, (12, 17), WALLS, **rep), -90, 0, 0), 42, 0)
    surf = surf + back + west + east
    ped = dict(kind="pedestrian", speed=(0.9, 1.6), wiggle=1.5, wiggle_period=(15, 40), size=(0.92, 1.08), mid=(0.3, 0.7))
    return TwinSpec(
        name="croatia",
        description="Old-town square: pedestrians, strong barrel distortion (k about -0.5), repetitive facades.",
        cameras=(
            CameraSpec("cam0", 1280, 720, 980.0, -0.5, (-16.0, -24.0, 13.0), (2.0, 24.0, 2.0), 15.0, 0.0, pp_offset=(6.0, -4.0)),
            CameraSpec("cam1", 960, 540, 650.0, -0.42, (21.0, -17.0, 10.0), (-4.0, 27.0, 3.0), 10.0, 4.37, roll_deg=1.2, pp_offset=(-3.0, 2.0)),
        ),
        surfaces=surf,
        objects=(
            ObjectGroup(start=(-48, 2, 0), end=(48, 36, 0), count=24, spread=12, **ped),
            ObjectGroup(start=(-8, -40, 0), end=(12, 50, 0), count=22, spread=14, **ped),
            ObjectGroup(start=(40, -12, 0), end=(-40, 42, 0), count=22, spread=10, **ped),
        ),
        sky=SkySpec(cloud_cover=0.2, haze_distance=6000.0, sun=(0.5, -0.3, 0.8)),
        duration=90.0,
    )


def _newyork() -> TwinSpec:
    surf = (
        ground(-400, -300, 400, 0, material="paving", rgb=(0.55, 0.54, 0.52), cell=(1.5, 1.5), jitter=0.2, contrast=0.2),
        wall_x(-400, 400, 0, -1.5, 0, cell=(2.0, 0.75)),
        ground(-9000, 0, 9000, 2600, z=-1.5, material="water", rgb=(0.2, 0.3, 0.36), contrast=0.12, noise_scale=40.0),
        ground(-9000, 2600, 9000, 9000, material="asphalt", rgb=(0.42, 0.41, 0.4), contrast=0.2, noise_scale=60.0),
        wall_x(-9000, 9000, 2600, -1.5, 0.5, cell=(3.0, 1.0)),
    )
    rng = np.random.default_rng(21)
    for _ in range(46):
        x = float(rng.uniform(-2200, 2200))
        y = float(rng.uniform(2680, 3700))
        w, d = float(rng.uniform(30, 80)), float(rng.uniform(30, 70))
        h = float(rng.uniform(40, 120) if abs(x) > 900 else rng.uniform(60, 380))
        rgb = tuple(float(c) for c in MODERN[rng.integers(len(MODERN))])
        surf += box(round(x, 1), round(y, 1), round(w, 1), round(d, 1), round(h, 1), float(rng.uniform(-8, 8)),
                    rgb=rgb, cell=(3.2, 4.0), window=(2.0, 2.8), jitter=0.45, window_rgb=(0.2, 0.25, 0.32), contrast=0.15, noise_scale=8.0)
    return TwinSpec(
        name="newyork",
        description="Distant skyline over water; very different focal lengths (3x); ships and planes.",
        cameras=(
            CameraSpec("cam0", 1280, 720, 1250.0, -0.05, (0.0, -60.0, 25.0), (0.0, 2900.0, 110.0), 30.0, 0.0),
            CameraSpec("cam1", 960, 540, 410.0, -0.16, (250.0, -120.0, 35.0), (-100.0, 2500.0, 260.0), 25.0, -2.63, pp_offset=(4.0, 3.0)),
        ),
        surfaces=surf,
        objects=(
            ObjectGroup("ship", 10, (-1500, 1100, -1.5), (1500, 1100, -1.5), (4.0, 9.0), spread=500, size=(0.6, 2.5), wiggle=5, wiggle_period=(60, 120), mid=(0.38, 0.62)),
            ObjectGroup("plane", 12, (-6000, 3000, 350), (6000, 2200, 250), (70.0, 95.0), spread=700, z_spread=350, size=(0.8, 1.3), wiggle=30, wiggle_period=(60, 120), mid=(0.44, 0.56)),
        ),
        sky=SkySpec(cloud_cover=0.25, haze_distance=9000.0, cloud_height=2500.0),
        duration=60.0,
        min_objects_both=15,
    )


def _timesq() -> TwinSpec:
    surf = (
        ground(-9, -80, 9, 300, material="asphalt", rgb=(0.3, 0.3, 0.31), contrast=0.25, noise_scale=3.0),
        ground(-22, -80, -9, 300, z=0.15, material="paving", rgb=(0.6, 0.58, 0.55), cell=(1.2, 1.2), jitter=0.2),
        ground(9, -80, 22, 300, z=0.15, material="paving", rgb=(0.6, 0.58, 0.55), cell=(1.2, 1.2), jitter=0.2),
        ground(-9, 28, 9, 33, z=0.01, material="paving", rgb=(0.85, 0.85, 0.82), cell=(0.6, 5.0), jitter=0.05),
        ground(-9, 88, 9, 93, z=0.01, material="paving", rgb=(0.85, 0.85, 0.82), cell=(0.6, 5.0), jitter=0.05),
    )
    def side(seed, x, deg, x0, x1):
        fs = rotate_about(row(seed, x0, x1, 0, 20, (40, 130), MODERN, cell=(3.0, 3.6), window=(1.8, 2.4), jitter=0.5, widths=(18, 35)), deg, 0, 0)
        return shift(fs, x, 0)

    surf += side(31, -22, 90, -80, 300) + side(32, 22, -90, -300, 80)
    # billboards: bright panels just in front of the lower facades
    rng = np.random.default_rng(33)
    for xs, sgn in ((-21.7, 1), (21.7, -1)):
        y = -20.0
        while y < 220:
            h0, hh, ww = float(rng.uniform(5, 12)), float(rng.uniform(6, 16)), float(rng.uniform(8, 20))
            surf += (Surface(origin=(xs, y, h0), edge_u=(0.0, ww, 0.0), edge_v=(0.0, 0.0, hh),
                             material="billboard", rgb=(0.2, 0.2, 0.22), cell=(float(rng.uniform(1.5, 4)), float(rng.uniform(1.5, 4))),
                             window=(1.3, 1.3), contrast=0.4),)
            y += ww + float(rng.uniform(2, 15))
    ped = dict(kind="pedestrian", speed=(0.9, 1.7), wiggle=0.6, wiggle_period=(10, 30), size=(0.9, 1.1), mid=(0.15, 0.5))
    return TwinSpec(
        name="timesq",
        description="Street canyon with billboards: dense pedestrians and cars, same frame rate.",
        cameras=(
            CameraSpec("cam0", 1280, 720, 950.0, -0.12, (-5.0, -40.0, 28.0), (0.0, 60.0, 0.0), 29.0, 0.0),
            CameraSpec("cam1", 1024, 576, 880.0, -0.2, (8.0, -22.0, 18.0), (-3.0, 70.0, 2.0), 29.0, 2.71, roll_deg=-1.0),
        ),
        surfaces=surf,
        objects=(
            ObjectGroup(start=(-15.5, -60, 0.15), end=(-15.5, 220, 0.15), count=32, spread=4.5, **ped),
            ObjectGroup(start=(15.5, -60, 0.15), end=(15.5, 220, 0.15), count=32, spread=4.5, **ped),
            ObjectGroup("pedestrian", 14, (-17, 30.5, 0), (17, 30.5, 0), (1.0, 1.6), spread=1.8, size=(0.9, 1.1), mid=(0.2, 0.8)),
            ObjectGroup("pedestrian", 14, (-17, 90.5, 0), (17, 90.5, 0), (1.0, 1.6), spread=1.8, size=(0.9, 1.1), mid=(0.2, 0.8)),
            ObjectGroup("car", 13, (-4.5, -100, 0), (-4.5, 280, 0), (4.0, 12.0), spread=2.0, size=(0.9, 1.15), both_ways=False, mid=(0.25, 0.45)),
            ObjectGroup("car", 13, (4.5, 280, 0), (4.5, -100, 0), (4.0, 12.0), spread=2.0, size=(0.9, 1.15), both_ways=False, mid=(0.5, 0.7)),
        ),
        sky=SkySpec(cloud_cover=0.35, haze_distance=3000.0, sun=(0.2, 0.3, 0.9)),
        duration=45.0,
    )


def _aalshav() -> TwinSpec:
    lowc = dict(contrast=0.06, noise_scale=30.0)
    quay = dict(material="paving", rgb=(0.55, 0.52, 0.48), cell=(1.2, 1.2), jitter=0.3, contrast=0.25, noise_scale=4.0)
    surf = (
        ground(-3000, -1500, 350, 0, **quay),  # near cam0: only cam0 sees it up close
        ground(350, -1500, 1250, 0, material="grass", rgb=(0.42, 0.48, 0.36), **lowc),
        ground(1250, -1500, 4000, 0, **quay),
        ground(-3000, 0, 4000, 420, z=-1.0, material="water", rgb=(0.36, 0.42, 0.45), contrast=0.04, noise_scale=30.0),
        ground(-3000, 420, 350, 3000, **quay),
        ground(350, 420, 1250, 3000, material="grass", rgb=(0.44, 0.49, 0.38), **lowc),
        ground(1250, 420, 4000, 3000, **quay),
    )
    # textured surroundings behind each camera: the cameras face each other, so each one
    # sees only the other's surroundings; the common view is the channel between them
    surf += row(41, -260, 60, -70, -14, (8, 14), WALLS, jitter=0.35)
    surf += row(42, 1640, 1950, 600, 14, (10, 22), MODERN, jitter=0.4)
    surf += (wall_x(-3000, 4000, 0, -1.0, 0.0, cell=(2.0, 0.8)), wall_x(-3000, 4000, 420, -1.0, 0.0, cell=(2.0, 0.8)))
    return TwinSpec(
        name="aalshav",
        description="Harbour channel seen from opposite ends: wildly different viewpoints, the overlap is a narrow featureless band of water and flat shore (failure case).",
        cameras=(
            CameraSpec("cam0", 1280, 720, 1100.0, -0.12, (0.0, -30.0, 12.0), (700.0, 230.0, 0.0), 20.0, 0.0),
            CameraSpec("cam1", 960, 540, 2250.0, -0.02, (1600.0, 560.0, 22.0), (650.0, 200.0, 0.0), 18.0, 3.18),
        ),
        surfaces=surf,
        objects=(ObjectGroup("ship", 26, (-400, 210, -1.0), (2000, 210, -1.0), (3.0, 7.0), spread=130, size=(0.4, 1.2), wiggle=4, wiggle_period=(60, 120), mid=(0.25, 0.6)),),
        sky=SkySpec(cloud_cover=0.15, haze_distance=3500.0, horizon_rgb=(0.8, 0.83, 0.86), haze_rgb=(0.8, 0.83, 0.86)),
        duration=80.0,
    )


def _harbour_front(seed, y_front, palette, jitter, cell=(3.0, 3.4), window=(1.2, 1.8), x0=-400, x1=400, depth=16, heights=(10, 24)):
    return row(seed, x0, x1, y_front, depth, heights, palette, cell=cell, window=window, jitter=jitter)


def _branhot() -> TwinSpec:
    surf = (
        ground(-600, -200, 600, 0, material="paving", rgb=(0.55, 0.5, 0.46), cell=(1.0, 0.5), jitter=0.3, contrast=0.25),
        wall_x(-600, 600, 0, -1.5, 0, cell=(1.2, 0.5), jitter=0.3),
        ground(-600, 0, 600, 150, z=-1.5, material="water", rgb=(0.22, 0.32, 0.35), contrast=0.12, noise_scale=12.0),
        wall_x(-600, 600, 150, -1.5, 0, cell=(1.2, 0.5), jitter=0.3),
        ground(-600, 150, 600, 158, material="paving", rgb=(0.6, 0.57, 0.52), cell=(0.6, 0.6), jitter=0.3, contrast=0.25),
        ground(-600, 158, 600, 166, z=0.01, material="asphalt", rgb=(0.55, 0.3, 0.27), contrast=0.2, noise_scale=2.0),
        ground(-600, 166, 600, 700, material="paving", rgb=(0.5, 0.5, 0.48), cell=(1.5, 0.75), jitter=0.3, contrast=0.25),
    )
    surf += _harbour_front(51, 172, WALLS + MODERN, 0.5, x0=-350, x1=350, heights=(9, 26))
    return TwinSpec(
        name="branhot",
        description="Harbour from a hotel: well-textured quay and facades, moderate baseline; ships and bikes (easy).",
        cameras=(
            CameraSpec("cam0", 1280, 720, 1080.0, -0.15, (-20.0, -60.0, 25.0), (0.0, 170.0, 6.0), 15.0, 0.0),
            CameraSpec("cam1", 1280, 720, 1400.0, -0.08, (25.0, -55.0, 22.0), (10.0, 175.0, 8.0), 15.0, 1.83, roll_deg=0.8),
        ),
        surfaces=surf,
        objects=(
            ObjectGroup("ship", 8, (-500, 75, -1.5), (500, 75, -1.5), (1.5, 4.5), spread=40, size=(0.3, 0.7), wiggle=3, wiggle_period=(40, 90), mid=(0.4, 0.6)),
            ObjectGroup("bike", 32, (-400, 162, 0), (400, 162, 0), (3.5, 6.5), spread=2.5, size=(0.95, 1.05), wiggle=0.3, wiggle_period=(8, 20), mid=(0.43, 0.57)),
        ),
        sky=SkySpec(cloud_cover=0.3, haze_distance=8000.0),
        duration=90.0,
    )


def _branpor() -> TwinSpec:
    surf = (
        ground(-1500, -600, 1500, 0, material="paving", rgb=(0.5, 0.5, 0.49), cell=(2.0, 2.0), jitter=0.15),
        wall_x(-1500, 1500, 0, -1.5, 0, cell=(1.5, 0.6), jitter=0.1),
        ground(-1500, 0, 1500, 420, z=-1.5, material="water", rgb=(0.2, 0.28, 0.32), contrast=0.1, noise_scale=15.0),
        wall_x(-1500, 1500, 420, -1.5, 0, cell=(1.5, 0.6), jitter=0.1),
        ground(-1500, 420, 1500, 1500, material="paving", rgb=(0.52, 0.52, 0.5), cell=(2.0, 2.0), jitter=0.15),
    )
    # identical warehouses with identical windows: repetition
    for i in range(9):
        surf += box(-480 + i * 120, 470, 100, 40, 16, rgb=(0.62, 0.6, 0.56), cell=(4.0, 5.0), window=(2.2, 1.2), jitter=0.02, contrast=0.12, noise_scale=5.0, roof_rgb=(0.35, 0.36, 0.38))
    for i in range(6):  # container-like stacks
        surf += box(-300 + i * 110, 540, 80, 14, 8, rgb=(0.6, 0.2, 0.15), material="billboard", cell=(6.0, 2.6), window=(5.8, 2.4), contrast=0.2, roof_rgb=(0.3, 0.3, 0.3))
    return TwinSpec(
        name="branpor",
        description="Port basin with identical warehouses (repetition) seen from two cameras 600 m apart (wide baseline); ships.",
        cameras=(
            CameraSpec("cam0", 1280, 720, 1300.0, -0.1, (-300.0, -90.0, 30.0), (0.0, 300.0, 2.0), 20.0, 0.0),
            CameraSpec("cam1", 1024, 576, 1140.0, -0.14, (320.0, -60.0, 36.0), (0.0, 310.0, 4.0), 15.0, -1.41),
        ),
        surfaces=surf,
        objects=(ObjectGroup("ship", 25, (-900, 250, -1.5), (900, 250, -1.5), (2.0, 6.0), spread=110, size=(0.3, 1.0), wiggle=4, wiggle_period=(40, 100), mid=(0.36, 0.64)),),
        sky=SkySpec(cloud_cover=0.3, haze_distance=7000.0),
        duration=80.0,
    )


def _rottpor() -> TwinSpec:
    surf = (
        ground(-4000, -800, 4000, 0, material="paving", rgb=(0.48, 0.48, 0.47), cell=(2.0, 2.0), jitter=0.15),
        wall_x(-4000, 4000, 0, -1.5, 0, cell=(1.5, 0.6)),
        ground(-6000, 0, 6000, 1500, z=-1.5, material="water", rgb=(0.25, 0.3, 0.33), contrast=0.1, noise_scale=25.0),
        wall_x(-6000, 6000, 1500, -1.5, 0, cell=(2.0, 0.8)),
        ground(-6000, 1500, 6000, 8000, material="asphalt", rgb=(0.45, 0.45, 0.43), contrast=0.2, noise_scale=50.0),
    )
    rng = np.random.default_rng(71)
    for _ in range(26):  # terminal sheds, offices and crane-like towers on the far bank
        x, y = float(rng.uniform(-1800, 1800)), float(rng.uniform(1540, 2300))
        tall = rng.random() < 0.3
        w, d = (float(rng.uniform(8, 14)), float(rng.uniform(8, 14))) if tall else (float(rng.uniform(60, 160)), float(rng.uniform(30, 60)))
        h = float(rng.uniform(40, 70) if tall else rng.uniform(12, 30))
        rgb = tuple(float(c) for c in [(0.7, 0.25, 0.15), (0.25, 0.35, 0.55), (0.7, 0.7, 0.68), (0.55, 0.55, 0.5)][rng.integers(4)])
        surf += box(round(x, 1), round(y, 1), round(w, 1), round(d, 1), round(h, 1), float(rng.uniform(-5, 5)), rgb=rgb,
                    cell=(4.0, 4.0), window=(2.0, 1.5), jitter=0.4, contrast=0.18, noise_scale=6.0)
    return TwinSpec(
        name="rottpor",
        description="Port under a big cloudy sky: the horizon sits low, most of the image is sky with clouds; ships.",
        cameras=(
            CameraSpec("cam0", 1280, 720, 1570.0, -0.08, (0.0, -20.0, 40.0), (0.0, 1800.0, 150.0), 25.0, 0.0),
            CameraSpec("cam1", 960, 540, 950.0, -0.2, (380.0, -40.0, 30.0), (-80.0, 1700.0, 170.0), 15.0, 2.29),
        ),
        surfaces=surf,
        objects=(ObjectGroup("ship", 26, (-2200, 900, -1.5), (2200, 900, -1.5), (3.0, 8.0), spread=450, size=(0.5, 1.8), wiggle=5, wiggle_period=(60, 120), mid=(0.38, 0.62)),),
        sky=SkySpec(cloud_cover=0.55, cloud_height=1800.0, cloud_scale=2500.0, haze_distance=9000.0, zenith_rgb=(0.4, 0.55, 0.8)),
        duration=75.0,
    )


def _texair() -> TwinSpec:
    surf = (
        ground(-8000, -2000, 8000, 8000, material="grass", rgb=(0.38, 0.47, 0.3), contrast=0.2, noise_scale=40.0),
        ground(-1500, 700, 1500, 760, z=0.02, material="asphalt", rgb=(0.33, 0.33, 0.34), contrast=0.2, noise_scale=4.0),
    )
    for i in range(7):  # hangars and sheds on the far side of the field
        surf += box(-520 + i * 160, 2150 + 30 * (i % 2), 110, 50, 18 + 4 * (i % 3), rgb=[(0.6, 0.62, 0.64), (0.55, 0.45, 0.35), (0.7, 0.7, 0.7)][i % 3],
                    cell=(5.0, 4.0), window=(3.5, 2.2), jitter=0.4, contrast=0.2, noise_scale=6.0, roof_rgb=(0.4, 0.3, 0.25))
    surf += box(200, 1950, 12, 12, 36, rgb=(0.85, 0.85, 0.8), cell=(3.0, 4.0), window=(2.0, 2.6), jitter=0.3)  # tower
    return TwinSpec(
        name="texair",
        description="Air show over an airfield: fast jets; the second camera is zoomed in about 10x.",
        cameras=(
            CameraSpec("cam0", 1280, 720, 900.0, -0.2, (0.0, 0.0, 8.0), (0.0, 1500.0, 160.0), 10.0, 0.0),
            CameraSpec("cam1", 1280, 720, 9000.0, 0.0, (40.0, 10.0, 8.0), (-60.0, 2100.0, 75.0), 10.0, 1.55),
        ),
        surfaces=surf,
        objects=(ObjectGroup("jet", 46, (-6000, 2050, 45), (6000, 2050, 45), (150.0, 250.0), spread=110, z_spread=100, size=(0.9, 1.1), wiggle=20, wiggle_period=(20, 40), mid=(0.485, 0.5)),),
        sky=SkySpec(cloud_cover=0.35, haze_distance=12000.0),
        duration=120.0,
    )


def _lauwhav() -> TwinSpec:
    lowc = dict(contrast=0.18, noise_scale=12.0)
    surf = (
        ground(-5000, -2000, 5000, 0, material="field", rgb=(0.5, 0.52, 0.45), **lowc),
        Surface(origin=(-5000, 0, 0), edge_u=(10000, 0, 0), edge_v=(0, 30, -4.5), material="sand", rgb=(0.62, 0.6, 0.52), contrast=0.22, noise_scale=6.0),
        ground(-8000, 30, 8000, 9000, z=-4.5, material="water", rgb=(0.4, 0.45, 0.47), contrast=0.06, noise_scale=30.0),
    )
    # two breakwaters running obliquely out to sea: sloped stone flanks and a flat crest
    for x0, ang in ((-260.0, 62.0), (330.0, 112.0)):
        c, s_ = np.cos(np.radians(ang)), np.sin(np.radians(ang))
        L = 420.0
        axis = (round(L * c, 3), round(L * s_, 3), 0.0)
        nx, ny = -s_, c  # horizontal normal of the breakwater axis
        for side in (-1.0, 1.0):
            o = (round(x0 + side * 6 * nx, 3), round(30 + side * 6 * ny, 3), -1.5)
            surf += (Surface(origin=o, edge_u=axis, edge_v=(round(side * 7 * nx, 3), round(side * 7 * ny, 3), -3.0), material="sand",
                             rgb=(0.5, 0.49, 0.45), contrast=0.4, noise_scale=2.5),)
        surf += (Surface(origin=(round(x0 - 6 * nx, 3), round(30 - 6 * ny, 3), -1.5), edge_u=axis, edge_v=(round(12 * nx, 3), round(12 * ny, 3), 0.0),
                         material="field", rgb=(0.56, 0.55, 0.5), contrast=0.3, noise_scale=3.0),)
    return TwinSpec(
        name="lauwhav",
        description="Hazy, low-contrast harbour mouth without Manhattan structure (no buildings): ships.",
        cameras=(
            CameraSpec("cam0", 1280, 720, 1060.0, -0.1, (-60.0, -40.0, 14.0), (80.0, 600.0, -4.0), 20.0, 0.0),
            CameraSpec("cam1", 1152, 648, 1050.0, -0.15, (140.0, -30.0, 11.0), (-40.0, 620.0, -4.0), 20.0, 0.87),
        ),
        surfaces=surf,
        objects=(ObjectGroup("ship", 26, (-1200, 520, -4.5), (1200, 520, -4.5), (2.5, 6.5), spread=220, size=(0.3, 0.9), wiggle=6, wiggle_period=(50, 100), mid=(0.43, 0.57)),),
        sky=SkySpec(cloud_cover=0.0, haze_distance=1300.0, haze_rgb=(0.75, 0.76, 0.77), horizon_rgb=(0.75, 0.76, 0.77), zenith_rgb=(0.66, 0.7, 0.75), ambient=0.75),
        duration=75.0,
        noise_sigma=2.0,
    )


TWINS: dict[str, TwinSpec] = {
    s.name: s for s in (_croatia(), _newyork(), _timesq(), _aalshav(), _branhot(), _branpor(), _rottpor(), _texair(), _lauwhav())
}
"""The nine default twins, by name (croatia, newyork, timesq, aalshav, branhot, branpor,
rottpor, texair, lauwhav)."""


# ---------------------------------------------------------------- lookup (no rendering imports)
def resolve_spec(name: str | TwinSpec, duration: float | None = None, **overrides) -> TwinSpec:
    """The preset `name` (or a given spec) with `duration` and field overrides applied."""
    if isinstance(name, TwinSpec):
        spec = name
    else:
        if name not in TWINS:
            raise ValueError(f"unknown twin {name!r}; known twins: {sorted(TWINS)}")
        spec = TWINS[name]
    fields = {f.name for f in dataclasses.fields(TwinSpec)}
    unknown = sorted(set(overrides) - fields)
    if unknown:
        raise ValueError(f"twin {spec.name!r}: unknown spec field(s) {unknown}; fields are {sorted(fields)}")
    if duration is not None:
        overrides["duration"] = float(duration)
    spec = dataclasses.replace(spec, **overrides) if overrides else spec
    return validate_spec(spec)


def twin_cameras(name: str | TwinSpec) -> list[str]:
    """Camera names of a twin, e.g. ["cam0", "cam1"]."""
    return [c.name for c in resolve_spec(name).cameras]
