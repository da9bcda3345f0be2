"""Generating a twin: exact ground truth files, videos and backgrounds, determinism.

Fast: a tiny spec (low resolution, a second of video)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from webcam3d import io
from webcam3d.schemas import OBJECTS, POINTS3D, VISIBILITY
from webcam3d.synth import build_world, generate_twin

from .common import colmap_project, tiny_spec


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
