"""Generate a synthetic twin: videos, exact ground truth, control points, backgrounds."""

from __future__ import annotations

import dataclasses
import logging
import time
import zlib
from pathlib import Path

import numpy as np
import cv2
import pandas as pd
from tqdm import tqdm

from webcam3d import io
from webcam3d.camera import Camera, Intrinsics, Pose
from webcam3d.schemas import CONTROL_POINTS, OBJECTS, POINTS3D, VISIBILITY
from webcam3d.synth.objects import Objects, make_objects
from webcam3d.synth.presets import TWINS, resolve_spec, twin_cameras  # noqa: F401 (re-exported)
from webcam3d.synth.render import VIS_COLUMNS, CameraRenderer, SensorNoise, codec_offset, to_u8
from webcam3d.synth.scene import StaticScene, render_static, world_rays
from webcam3d.synth.spec import TwinSpec, scaled_camera, validate_spec

log = logging.getLogger(__name__)
Array = np.ndarray


# ---------------------------------------------------------------- spec handling
def build_cameras(spec: TwinSpec) -> list[tuple[Camera, float, float]]:
    """(Camera, fps, t0) per camera spec, after applying spec.scale."""
    out = []
    for c in spec.cameras:
        c = scaled_camera(c, spec.scale)
        intr = Intrinsics(int(c.width), int(c.height), float(c.f), c.width / 2 + c.pp_offset[0], c.height / 2 + c.pp_offset[1], float(c.k))
        pose = Pose.look_at(c.centre, c.target, roll_deg=c.roll_deg)
        out.append((Camera(c.name, intr, pose), float(c.fps), float(c.t0)))
    return out


def n_frames(spec: TwinSpec, fps: float) -> int:
    return int(np.floor(spec.duration * fps + 1e-9))


def time_span(spec: TwinSpec, cams) -> tuple[float, float, float, float]:
    """(start of all, end of all, start of common, end of common) world times (s)."""
    starts = [t0 for _, _, t0 in cams]
    ends = [t0 + n_frames(spec, fps) / fps for _, fps, t0 in cams]
    return min(starts), max(ends), max(starts), min(ends)


def _rngs(spec: TwinSpec, seed: int, n: int) -> list[np.random.Generator]:
    ss = np.random.SeedSequence([int(seed), zlib.crc32(spec.name.encode())])
    return [np.random.default_rng(s) for s in ss.spawn(n)]


@dataclasses.dataclass
class World:
    spec: TwinSpec
    cams: list  # (Camera, fps, t0)
    scene: StaticScene
    objects: Objects
    noise_rngs: list


def build_world(spec: TwinSpec, seed: int = 0) -> World:
    """Cameras, static scene and object paths of a twin, deterministic from the seed."""
    r_scene, r_obj, *r_noise = _rngs(spec, seed, 2 + len(spec.cameras))
    cams = build_cameras(spec)
    _, _, c0, c1 = time_span(spec, cams)
    if c1 <= c0:
        raise ValueError(f"twin {spec.name!r}: the cameras' recordings do not overlap in time")
    margin = 0.05 * (c1 - c0)
    objects = make_objects(spec.objects, c0 + margin, c1 - margin, r_obj)
    return World(spec, cams, StaticScene(spec.surfaces, spec.sky, r_scene), objects, r_noise)


# ---------------------------------------------------------------- analytic visibility
def visible_samples(world: World, times: Array) -> Array:
    """Bool [n_cams x n_objects x n_times]: object centre inside the image (2 px margin),
    apparent size >= spec.min_object_px, not hidden by the static scene, object alive."""
    ob = world.objects
    n, m = len(ob), len(times)
    out = np.zeros((len(world.cams), n, m), bool)
    if not n:
        return out
    T = np.repeat(times[None], n, 0)
    ids = np.repeat(np.arange(n)[:, None], m, 1)
    alive = (ob.t_in[:, None] <= T) & (T <= ob.t_out[:, None])
    P = ob.position(T.ravel(), ids.ravel())
    size = np.array([ob.extent(i) for i in range(n)])[ids.ravel()]
    for c, (cam, _, _) in enumerate(world.cams):
        uv, z = cam.project(P)
        ok = cam.in_image(uv, margin=2.0) & (z > 0)
        ok &= cam.intrinsics.f * size / np.maximum(z, 1e-9) >= world.spec.min_object_px
        sel = np.flatnonzero(ok & alive.ravel())
        if len(sel):
            C = cam.pose.centre
            dvec = P[sel] - C
            dist = np.linalg.norm(dvec, axis=1)
            t_s, _ = world.scene.intersect(C, dvec / dist[:, None])
            ok[sel] &= t_s > dist - 0.1 * size[sel]
        out[c] = (ok & alive.ravel()).reshape(n, m)
    return out


def objects_in_both(world: World, dt: float = 0.2, min_time: float = 1.0) -> int:
    """Objects visible in every camera simultaneously for at least min_time seconds."""
    _, _, c0, c1 = time_span(world.spec, world.cams)
    times = np.arange(c0, c1, dt)
    vis = visible_samples(world, times)
    both = vis.all(axis=0)
    return int((both.sum(axis=1) * dt >= min_time - 1e-9).sum())


# ---------------------------------------------------------------- control points
def control_points(world: World, n: int, rng: np.random.Generator, grid: int = 96) -> tuple[Array, list[Array]]:
    """n static points spread over the overlap of all cameras, visible and unoccluded in each
    (not on water or sky), spread by farthest-point sampling in the narrowest camera's image.

    Returns (X [n x 3] world, [uv [n x 2] distorted px per camera])."""
    order = sorted(range(len(world.cams)), key=lambda c: -world.cams[c][0].intrinsics.f / world.cams[c][0].intrinsics.width)
    cams = [world.cams[c][0] for c in order]  # sample in the narrowest view: it bounds the overlap
    cam0 = cams[0]
    W, H = cam0.intrinsics.width, cam0.intrinsics.height
    gx, gy = grid, max(4, int(grid * H / W))
    u = (np.arange(gx) + rng.uniform(0.2, 0.8, gx)) * W / gx
    v = (np.arange(gy) + rng.uniform(0.2, 0.8, gy)) * H / gy
    uv0 = np.stack(np.meshgrid(u, v), -1).reshape(-1, 2)
    C0 = cam0.pose.centre
    t, idx = world.scene.intersect(C0, world_rays(cam0, uv0))
    haze = world.spec.sky.haze_distance
    ok = (idx >= 0) & (t < 1.5 * haze)
    ok[ok] &= ~world.scene.is_water[idx[ok]]
    X = C0 + np.where(np.isfinite(t), t, 0.0)[:, None] * world_rays(cam0, uv0)
    ok &= cam0.in_image(uv0, margin=8.0)
    for cam in cams[1:]:
        uvb, z = cam.project(X)
        ok &= cam.in_image(np.where(np.isfinite(uvb), uvb, -1e9), margin=8.0) & (z > 0)
        sel = np.flatnonzero(ok)
        if len(sel):
            C = cam.pose.centre
            d = X[sel] - C
            dist = np.linalg.norm(d, axis=1)
            tb, ib = world.scene.intersect(C, d / dist[:, None])
            good = (np.abs(tb - dist) < 1e-4 * dist + 1e-3) & (ib == idx[sel]) & (dist < 1.5 * haze)
            ok[sel] &= good
    cand = np.flatnonzero(ok)
    if len(cand) < n:
        raise ValueError(f"twin {world.spec.name!r}: only {len(cand)} static points are visible in all cameras (need {n})")
    # farthest-point sampling in camera 0's image: points spread over the overlap
    pts = uv0[cand]
    chosen = [int(rng.integers(len(cand)))]
    d2 = np.sum((pts - pts[chosen[0]]) ** 2, 1)
    for _ in range(n - 1):
        k = int(np.argmax(d2))
        chosen.append(k)
        d2 = np.minimum(d2, np.sum((pts - pts[k]) ** 2, 1))
    Xc = X[cand[chosen]]
    return Xc, [cam.project(Xc)[0] for cam, _, _ in world.cams]


# ---------------------------------------------------------------- main entry
def object_table(world: World) -> pd.DataFrame:
    """Ground-truth centres at every frame time of every camera plus a fine grid (world clock)."""
    spec, ob = world.spec, world.objects
    t_a, t_b, _, _ = time_span(spec, world.cams)
    times = [np.arange(t_a, t_b + spec.objects_dt, spec.objects_dt)]
    for _, fps, t0 in world.cams:
        times.append(t0 + np.arange(n_frames(spec, fps)) / fps)
    times = np.unique(np.round(np.concatenate(times), 9))
    parts = []
    for i in range(len(ob)):
        ti = times[(times >= ob.t_in[i]) & (times <= ob.t_out[i])]
        if not len(ti):
            continue
        P = ob.position(ti, np.full(len(ti), i))
        parts.append(pd.DataFrame({"object_id": i, "kind": ob.kind[i], "t": ti, "x": P[:, 0], "y": P[:, 1], "z": P[:, 2]}))
    if not parts:
        return pd.DataFrame({c: pd.Series(dtype=d) for c, d in (("object_id", "int64"), ("kind", "object"), ("t", "float64"), ("x", "float64"), ("y", "float64"), ("z", "float64"))})
    df = pd.concat(parts, ignore_index=True)
    df["object_id"] = df["object_id"].astype(np.int64)
    return df


def write_static_truth(world: World, seed: int, out: Path) -> None:
    """Ground truth that needs no rendering: ground_truth/{cameras.json, objects.parquet,
    points3d.parquet} and control_points.csv."""
    spec = world.spec
    gt = out / "ground_truth"
    io.write_json({cam.name: io.camera_record(cam, fps, t0) for cam, fps, t0 in world.cams}, gt / "cameras.json")
    io.write_table(object_table(world), gt / "objects.parquet", OBJECTS)
    Xcp, uvs = control_points(world, spec.control_points, _rngs(spec, seed + 7919, 1)[0])
    io.write_table(pd.DataFrame({"point_id": np.arange(len(Xcp)), "x": Xcp[:, 0], "y": Xcp[:, 1], "z": Xcp[:, 2]}), gt / "points3d.parquet", POINTS3D)
    cp = pd.concat(
        [pd.DataFrame({"point_id": np.arange(len(Xcp)), "camera": cam.name, "x": uv[:, 0], "y": uv[:, 1]}) for (cam, _, _), uv in zip(world.cams, uvs)],
        ignore_index=True,
    )
    CONTROL_POINTS.validate(cp, "control_points.csv")
    cp.to_csv(out / "control_points.csv", index=False, float_format="%.4f")


def render_camera(world: World, cam: Camera, fps: float, t0: float, rng: np.random.Generator, out: Path, timings: dict[str, float], vis_rows: list, progress: bool) -> int:
    """Write background_<cam>.png and <cam>.mp4 of one camera; appends the per-frame
    visibility records to vis_rows and the static/video times to timings. Returns the
    number of frames."""
    spec = world.spec
    ss = spec.supersample
    t1 = time.perf_counter()
    img, depth, rays = render_static(world.scene, cam, ss)
    io.write_image(to_u8(img[..., ::-1]), out / f"background_{cam.name}.png")
    timings[f"static_{cam.name}"] = time.perf_counter() - t1
    log.info("twin %s: static render of %s (%dx%d, ss=%d) in %.1f s", spec.name, cam.name, cam.intrinsics.width, cam.intrinsics.height, ss, timings[f"static_{cam.name}"])
    t1 = time.perf_counter()
    rend = CameraRenderer(cam, world.scene, world.objects, ss, img, depth, rays)
    offset = codec_offset(rend.static_u8, fps, out / f".codec_{cam.name}.mp4")
    noise = SensorNoise(rend.static_u8, spec.noise_sigma, spec.noise_gain, rng, offset=offset)
    nf = n_frames(spec, fps)

    def gen():
        for j in tqdm(range(nf), desc=f"{spec.name}/{cam.name}", unit="frame", disable=not progress, mininterval=2.0):
            frame, vis = rend.render(t0 + j / fps)
            if len(vis["object_id"]):
                vis_rows.append(pd.DataFrame({"camera": cam.name, "frame": j, **vis}))
            yield noise(frame)

    io.write_video(out / f"{cam.name}.mp4", gen(), fps, (cam.intrinsics.width, cam.intrinsics.height))
    timings[f"video_{cam.name}"] = time.perf_counter() - t1
    log.info("twin %s: %d frames of %s at %g fps in %.1f s", spec.name, nf, cam.name, fps, timings[f"video_{cam.name}"])
    return nf


def visibility_table(vis_rows: list[pd.DataFrame]) -> pd.DataFrame:
    """The per-frame records of all cameras as one table (columns: camera, frame, VIS_COLUMNS)."""
    cols = ["camera", "frame", *VIS_COLUMNS]
    vis_df = pd.concat(vis_rows, ignore_index=True) if vis_rows else pd.DataFrame({c: [] for c in cols})
    return vis_df[cols].astype({"frame": np.int64, "object_id": np.int64})


def make_manifest(world: World, seed: int, frames: dict[str, int], n_both: int, seen: pd.Series, timings: dict[str, float]) -> dict:
    """manifest.json of a generated twin. seen: number of cameras in which each object
    covers at least 4 pixels in some frame."""
    spec = world.spec
    return {
        "twin": spec.name,
        "seed": int(seed),
        "description": spec.description,
        "cameras": {
            cam.name: {"width": cam.intrinsics.width, "height": cam.intrinsics.height, "fps": fps, "t0": t0, "frames": frames[cam.name]}
            for cam, fps, t0 in world.cams
        },
        "frames": frames,
        "kinds": sorted(set(world.objects.kind)),
        "objects": len(world.objects),
        "objects_in_both": n_both,
        "objects_seen_by_all": int((seen == len(world.cams)).sum()),
        "duration": spec.duration,
        "timings": timings,
    }


def generate_twin(name: str | TwinSpec, out_dir: str | Path, seed: int = 0, duration: float | None = None, progress: bool = True, **overrides) -> dict:
    """Render twin `name` into out_dir (see module doc of webcam3d.synth); returns the manifest.

    Writes <cam>.mp4, background_<cam>.png, control_points.csv, manifest.json and
    ground_truth/{cameras.json, objects.parquet, visibility.parquet, points3d.parquet}."""
    t_start = time.perf_counter()
    cpu_start = time.process_time()
    spec = resolve_spec(name, duration, **overrides)
    out = Path(out_dir)
    gt = out / "ground_truth"
    gt.mkdir(parents=True, exist_ok=True)
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        world = build_world(spec, seed)
        timings: dict[str, float] = {}
        write_static_truth(world, seed, out)
        vis_rows: list[pd.DataFrame] = []
        frames = {}
        for (cam, fps, t0), rng in zip(world.cams, world.noise_rngs):
            frames[cam.name] = render_camera(world, cam, fps, t0, rng, out, timings, vis_rows, progress)
        vis_df = visibility_table(vis_rows)
        io.write_table(vis_df, gt / "visibility.parquet", VISIBILITY)
        n_both = objects_in_both(world)
        seen = vis_df[vis_df.pixels >= 4].groupby("object_id").camera.nunique()
        timings["total"] = time.perf_counter() - t_start
        timings["cpu_total"] = time.process_time() - cpu_start
        manifest = make_manifest(world, seed, frames, n_both, seen, timings)
        io.write_json(manifest, out / "manifest.json")
        log.info("twin %s: %d objects (%d in both), %s frames in %.1f s", spec.name, len(world.objects), n_both, frames, timings["total"])
        return manifest
    finally:
        cv2.setNumThreads(threads)
