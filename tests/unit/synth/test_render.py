"""Per-frame object rendering: objects drawn where pycolmap projects them, records and the
owner buffer consistent with the generated ground truth."""

from __future__ import annotations

import numpy as np

from webcam3d import io
from webcam3d.schemas import OBJECTS, VISIBILITY
from webcam3d.synth import build_world
from webcam3d.synth.render import CameraRenderer
from webcam3d.synth.scene import render_static

from .common import colmap_project, tiny_spec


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
