"""Synthetic twins: exact ground truth, determinism, validation, and the presets' traits.

Fast: tiny specs (low resolution, a second of video); the nine presets are checked
analytically (paths and static ray casts), without rendering video."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import cv2
import pandas as pd
import pycolmap
import pytest

from webcam3d import io
from webcam3d.schemas import OBJECTS, POINTS3D, VISIBILITY
from webcam3d.synth import TWINS, CameraSpec, ObjectGroup, SkySpec, Surface, TwinSpec, build_world, generate_twin, objects_in_both, resolve_spec, spec_from_dict, twin_cameras
from webcam3d.synth.generate import control_points
from webcam3d.synth.render import CameraRenderer
from webcam3d.synth.scene import render_static
from webcam3d.synth.spec import box


def tiny_spec(markers: bool = False, **kw) -> TwinSpec:
    """Two small cameras over a dark ground with one building; a few pedestrians and cars
    (or bright static markers)."""
    dark = not markers
    surf = (
        Surface((-60, -40, 0), (120, 0, 0), (0, 120, 0), "paving" if dark else "grass", (0.5, 0.48, 0.45) if dark else (0.1, 0.1, 0.1), cell=(1.0, 1.0), contrast=0.2 if dark else 0.0),
    ) + box(0, 45, 30, 10, 14, rgb=(0.7, 0.6, 0.5), cell=(3.0, 3.2), window=(1.2, 1.8), contrast=0.2 if dark else 0.0)
    if markers:
        objs = tuple(
            ObjectGroup("marker", 1, (x, y, z), (x, y, z), (1.0, 1.0), size=(0.5, 0.5))
            for x, y, z in ((-6, 10, 1), (5, 14, 2.5), (0, 22, 0.8), (-10, 26, 3), (9, 30, 1.5), (2, 18, 6))
        )
    else:
        objs = (
            ObjectGroup("pedestrian", 8, (-30, 15, 0), (30, 25, 0), (1.2, 1.6), spread=6, wiggle=0.5, mid=(0.4, 0.6)),
            ObjectGroup("car", 4, (-40, 8, 0), (40, 8, 0), (5.0, 8.0), spread=1.0, mid=(0.4, 0.6)),
        )
    spec = TwinSpec(
        name="tiny",
        description="test twin",
        cameras=(
            CameraSpec("cam0", 200, 150, 180.0, -0.3, (-8.0, -14.0, 7.0), (0.0, 20.0, 1.0), 10.0, 0.0, pp_offset=(2.0, -1.5)),
            CameraSpec("cam1", 160, 120, 130.0, -0.2, (9.0, -10.0, 5.0), (-2.0, 22.0, 2.0), 7.0, 0.37, roll_deg=2.0),
        ),
        surfaces=surf,
        objects=objs,
        sky=SkySpec(cloud_cover=0.3, haze_distance=5000.0),
        duration=1.5,
        min_objects_both=1,
        control_points=10,
    )
    return dataclasses.replace(spec, **kw)


def colmap_project(rec: dict, X: np.ndarray) -> np.ndarray:
    """Project world points through pycolmap's camera and pose built from a cameras.json record."""
    cam = pycolmap.Camera(model=rec["model"], width=rec["width"], height=rec["height"], params=rec["params"])
    p = rec["cam_from_world"]
    pose = pycolmap.Rigid3d(pycolmap.Rotation3d(np.array([p["qx"], p["qy"], p["qz"], p["qw"]])), np.array([p["tx"], p["ty"], p["tz"]]))
    return cam.img_from_cam(pose * np.asarray(X, float))


@pytest.fixture(scope="module")
def tiny_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny")
    manifest = generate_twin(tiny_spec(), out, seed=3, progress=False)
    return out, manifest


# ---------------------------------------------------------------- exactness
def test_markers_drawn_where_pycolmap_projects_them():
    spec = tiny_spec(markers=True, supersample=3)
    world = build_world(spec, seed=0)
    recs = {cam.name: io.camera_record(cam, fps, t0) for cam, fps, t0 in world.cams}
    X = world.objects.position(0.0)
    n_checked = 0
    for cam, _, _ in world.cams:
        img, depth, rays = render_static(world.scene, cam, spec.supersample)
        rend = CameraRenderer(cam, world.scene, world.objects, spec.supersample, img, depth, rays)
        frame, vis = rend.render(0.0)
        diff = np.abs(frame.astype(float) - rend.static_u8.astype(float)).sum(2)
        uv_ref = colmap_project(recs[cam.name], X)
        for k, oid in enumerate(vis["object_id"]):
            if vis["visible_fraction"][k] < 1 or vis["pixels"][k] < 4:
                continue
            x0, y0, x1, y1 = (int(vis[c][k]) for c in ("x0", "y0", "x1", "y1"))
            w = diff[y0:y1, x0:x1]
            yy, xx = np.mgrid[y0:y1, x0:x1] + 0.5  # pixel centres, COLMAP convention
            centroid = np.array([(w * xx).sum() / w.sum(), (w * yy).sum() / w.sum()])
            assert np.linalg.norm(centroid - uv_ref[oid]) < 0.5, (cam.name, oid, centroid, uv_ref[oid])
            n_checked += 1
    assert n_checked >= 8


def test_ground_truth_files_and_control_points_reproject(tiny_out):
    out, manifest = tiny_out
    recs = io.read_json(out / "ground_truth" / "cameras.json")
    assert set(recs) == {"cam0", "cam1"}
    for name, rec in recs.items():
        assert set(rec) == {"width", "height", "model", "params", "cam_from_world", "fps", "t0"}
        assert rec["model"] == "SIMPLE_DIVISION" and len(rec["params"]) == 4
    gt = io.read_gt_cameras(out / "ground_truth")
    assert gt["cam1"][2] == pytest.approx(0.37) and gt["cam1"][1] == 7.0
    pts = io.read_table(out / "ground_truth" / "points3d.parquet", POINTS3D)
    cp = io.read_control_points(out / "control_points.csv")
    assert len(pts) == 10 and set(cp.camera) == {"cam0", "cam1"}
    for name, rec in recs.items():
        c = cp[cp.camera == name].set_index("point_id").loc[pts.point_id]
        uv = colmap_project(rec, pts[["x", "y", "z"]].to_numpy())
        err = np.linalg.norm(uv - c[["x", "y"]].to_numpy(), axis=1)
        assert err.max() < 0.5
        assert ((uv >= 0) & (uv <= [rec["width"], rec["height"]])).all()
    # the control points lie on the static surface each camera sees at that pixel
    world = build_world(tiny_spec(), seed=3)
    for cam, _, _ in world.cams:
        c = cp[cp.camera == cam.name].set_index("point_id").loc[pts.point_id]
        rays = cam.intrinsics.rays(c[["x", "y"]].to_numpy()) @ cam.pose.R
        t, idx = world.scene.intersect(cam.pose.centre, rays)
        hitp = cam.pose.centre + t[:, None] * rays
        assert np.abs(hitp - pts[["x", "y", "z"]].to_numpy()).max() < 1e-3


def test_object_centres_land_on_rendered_objects(tiny_out):
    out, manifest = tiny_out
    spec = tiny_spec()
    world = build_world(spec, seed=3)
    recs = io.read_json(out / "ground_truth" / "cameras.json")
    objs = io.read_table(out / "ground_truth" / "objects.parquet", OBJECTS)
    vis = io.read_table(out / "ground_truth" / "visibility.parquet", VISIBILITY)
    assert len(vis) and set(vis.camera) == {"cam0", "cam1"}
    checked = 0
    for cam, fps, t0 in world.cams:
        img, depth, rays = render_static(world.scene, cam, spec.supersample)
        rend = CameraRenderer(cam, world.scene, world.objects, spec.supersample, img, depth, rays)
        ss = spec.supersample
        owner = np.full((cam.intrinsics.height * ss, cam.intrinsics.width * ss), -1, np.int64)
        for j in (0, 5, 9):
            t = t0 + j / fps
            _, _ = rend.render(t, owner=owner)
            at = objs[np.isclose(objs.t, t, atol=1e-6)]
            v = vis[(vis.camera == cam.name) & (vis.frame == j)].set_index("object_id")
            uv = colmap_project(recs[cam.name], at[["x", "y", "z"]].to_numpy())
            for oid, (x, y) in zip(at.object_id, uv):
                if oid not in v.index or v.loc[oid, "visible_fraction"] < 1 or v.loc[oid, "pixels"] < 3:
                    continue
                r = v.loc[oid]
                assert abs(r.x - x) < 0.01 and abs(r.y - y) < 0.01
                assert r.x0 <= x <= r.x1 and r.y0 <= y <= r.y1
                assert owner[int(y * ss), int(x * ss)] == oid  # the sub-pixel sample at the centre
                checked += 1
    assert checked >= 5


def test_objects_table_interpolates_linearly(tiny_out):
    out, _ = tiny_out
    objs = io.read_table(out / "ground_truth" / "objects.parquet", OBJECTS)
    world = build_world(tiny_spec(), seed=3)
    cam = world.cams[0][0]
    for oid, g in objs.groupby("object_id"):
        tm = 0.5 * (g.t.to_numpy()[1:] + g.t.to_numpy()[:-1])
        lin = np.stack([np.interp(tm, g.t, g[c]) for c in "xyz"], 1)
        true = world.objects.position(tm, np.full(len(tm), oid))
        a, _ = cam.project(lin)
        b, _ = cam.project(true)
        ok = np.isfinite(a).all(1) & np.isfinite(b).all(1)
        assert np.abs(a[ok] - b[ok]).max() < 0.05


def test_video_and_background(tiny_out):
    out, manifest = tiny_out
    vis = io.read_table(out / "ground_truth" / "visibility.parquet", VISIBILITY)
    for name, m in manifest["cameras"].items():
        info = io.video_info(out / f"{name}.mp4")
        assert (info["width"], info["height"]) == (m["width"], m["height"])
        assert info["frames"] == m["frames"] == int(1.5 * m["fps"])
        bg = io.read_image(out / f"background_{name}.png").astype(float)
        frames = np.stack([f for _, f in io.iter_frames(out / f"{name}.mp4")]).astype(float)
        # pixels no object ever touched (visible-mask boxes, dilated by 2 px)
        free = np.ones(bg.shape[:2], bool)
        for r in vis[(vis.camera == name) & (vis.pixels > 0)].itertuples():
            free[max(int(r.y0) - 2, 0) : int(r.y1) + 2, max(int(r.x0) - 2, 0) : int(r.x1) + 2] = False
        assert free.mean() > 0.5
        med = np.median(frames, axis=0)
        # what is left is noise and compression (mp4v at this tiny resolution smooths the
        # fine texture: a few DN) but no colour bias
        assert np.abs(med - bg)[free].mean() < 4.5
        assert np.abs((med - bg)[free].mean(axis=0)).max() < 1.0
        assert 0.5 < np.abs(frames[0] - bg)[free].mean() < 10.0  # noisy, but not wildly
    assert manifest["objects_in_both"] >= 1


# ---------------------------------------------------------------- determinism, errors
def test_deterministic_from_seed(tmp_path, tiny_out):
    out, _ = tiny_out
    again = tmp_path / "again"
    generate_twin(tiny_spec(), again, seed=3, progress=False)
    for f in ("ground_truth/objects.parquet", "ground_truth/visibility.parquet", "ground_truth/points3d.parquet"):
        pd.testing.assert_frame_equal(pd.read_parquet(out / f), pd.read_parquet(again / f))
    for f in ("control_points.csv", "ground_truth/cameras.json", "background_cam0.png", "background_cam1.png"):
        assert (out / f).read_bytes() == (again / f).read_bytes(), f
    a = [f for _, f in io.iter_frames(out / "cam0.mp4")]
    b = [f for _, f in io.iter_frames(again / "cam0.mp4")]
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    other = build_world(tiny_spec(), seed=4).objects
    assert not np.allclose(other.tm, build_world(tiny_spec(), seed=3).objects.tm)


def test_spec_errors():
    with pytest.raises(ValueError, match="unknown twin"):
        resolve_spec("atlantis")
    with pytest.raises(ValueError, match="unknown spec field"):
        resolve_spec("croatia", frobnicate=1)
    spec = tiny_spec()
    bad = dataclasses.replace(spec, cameras=(dataclasses.replace(spec.cameras[0], name="cam 0"), spec.cameras[1]))
    with pytest.raises(ValueError, match="bad camera name"):
        resolve_spec(bad)
    dup = dataclasses.replace(spec, cameras=(spec.cameras[0], spec.cameras[0]))
    with pytest.raises(ValueError, match="duplicate camera"):
        resolve_spec(dup)
    strong = dataclasses.replace(spec, cameras=(dataclasses.replace(spec.cameras[0], k=-3.0), spec.cameras[1]))
    with pytest.raises(ValueError, match="too strong"):
        resolve_spec(strong)
    with pytest.raises(ValueError, match="fps"):
        resolve_spec(dataclasses.replace(spec, cameras=(dataclasses.replace(spec.cameras[0], fps=0.0), spec.cameras[1])))
    with pytest.raises(ValueError, match="unknown kind"):
        resolve_spec(dataclasses.replace(spec, objects=(dataclasses.replace(spec.objects[0], kind="dragon"),)))
    with pytest.raises(ValueError, match="material"):
        resolve_spec(dataclasses.replace(spec, surfaces=(dataclasses.replace(spec.surfaces[0], material="lava"),)))
    with pytest.raises(ValueError, match="do not overlap in time"):
        build_world(dataclasses.replace(spec, cameras=(spec.cameras[0], dataclasses.replace(spec.cameras[1], t0=100.0))))
    with pytest.raises(ValueError, match="duration"):
        resolve_spec(spec, duration=-1)


# ---------------------------------------------------------------- the nine presets
PAPER = {  # Table 1 of the paper: fps pair and object kinds
    "croatia": ((15, 10), {"pedestrian"}),
    "newyork": ((30, 25), {"ship", "plane"}),
    "timesq": ((29, 29), {"pedestrian", "car"}),
    "aalshav": ((20, 18), {"ship"}),
    "branhot": ((15, 15), {"ship", "bike"}),
    "branpor": ((20, 15), {"ship"}),
    "rottpor": ((25, 15), {"ship"}),
    "texair": ((10, 10), {"jet"}),
    "lauwhav": ((20, 20), {"ship"}),
}


def test_presets_match_the_paper():
    assert set(TWINS) == set(PAPER)
    for name, spec in TWINS.items():
        fps, kinds = PAPER[name]
        assert tuple(c.fps for c in spec.cameras) == fps, name
        assert {g.kind for g in spec.objects} == kinds, name
        assert twin_cameras(name) == ["cam0", "cam1"]
        # own resolution, focal, k, pose per camera; offsets in seconds, not integer frames
        a, b = spec.cameras
        assert (a.width, a.height, a.f, a.k) != (b.width, b.height, b.f, b.k)
        dt = b.t0 - a.t0
        assert abs(dt * b.fps - round(dt * b.fps)) > 0.05 and abs(dt * a.fps - round(dt * a.fps)) > 0.05, name
        d = dataclasses.asdict(spec)
        assert spec_from_dict(json.loads(json.dumps(d))) == spec
    assert TWINS["croatia"].cameras[0].k <= -0.4
    f = sorted(c.f for c in TWINS["texair"].cameras)
    assert 8 <= f[1] / f[0] <= 12
    f = sorted(c.f for c in TWINS["newyork"].cameras)
    assert f[1] / f[0] >= 2.5


@pytest.mark.parametrize("name", sorted(TWINS))
def test_preset_objects_visible_in_both_and_control_points(name):
    spec = TWINS[name]
    world = build_world(spec, seed=0)
    assert objects_in_both(world) >= spec.min_objects_both
    assert spec.min_objects_both >= (15 if name == "newyork" else 20)
    X, uvs = control_points(world, spec.control_points, np.random.default_rng(0))
    assert len(X) == 20
    for (cam, _, _), uv in zip(world.cams, uvs):
        assert cam.in_image(uv, margin=5).all()
