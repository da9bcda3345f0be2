"""Build a small reconstruction directory (DESIGN.md output contract) with pycolmap:
two SIMPLE_DIVISION cameras looking at a cloud of coloured points, two object trajectories."""

from __future__ import annotations

from pathlib import Path

import cv2  # noqa: F401  (numpy/cv2 before pycolmap)
import numpy as np
import pandas as pd
import pycolmap

from webcam3d.camera import Camera, Intrinsics, Pose
from webcam3d.io import write_json, write_table
from webcam3d.schemas import CAMERAS, TRAJECTORIES


def scene(seed: int = 0):
    rng = np.random.default_rng(seed)
    intr = Intrinsics(640, 480, 500.0, 320.0, 240.0, -0.05)
    cams = [
        Camera("cam0", intr, Pose.look_at([-6.0, -20.0, 5.0], [0, 0, 0])),
        Camera("cam1", Intrinsics(640, 480, 620.0, 321.0, 239.0, -0.02), Pose.look_at([8.0, -18.0, 6.0], [0, 0, 0])),
    ]
    X = rng.uniform([-5, -5, 0], [5, 5, 3], size=(60, 3))
    colours = rng.integers(0, 256, size=(60, 3), dtype=np.uint8)
    t = np.linspace(0, 10, 21)
    traj = pd.DataFrame({
        "object_id": np.repeat([1, 2], len(t)),
        "t": np.tile(t, 2),
        "x": np.concatenate([-4 + 0.8 * t, 4 - 0.6 * t]),
        "y": np.concatenate([np.zeros_like(t), 2 + 0 * t]),
        "z": np.concatenate([0.5 + 0 * t, 1.0 + 0.05 * t]),
    })
    return cams, X, colours, traj


def make_recon_dir(path: str | Path, seed: int = 0) -> Path:
    path = Path(path)
    cams, X, colours, traj = scene(seed)
    rec = pycolmap.Reconstruction()
    uv_all = []
    for cid, cam in enumerate(cams, start=1):
        pc = pycolmap.Camera(model="SIMPLE_DIVISION", width=cam.intrinsics.width, height=cam.intrinsics.height,
                             params=cam.intrinsics.params, camera_id=cid)
        rec.add_camera_with_trivial_rig(pc)
        uv, _ = cam.project(X)
        uv_all.append(uv)
        img = pycolmap.Image(name=f"{cam.name}.png", keypoints=uv, camera_id=cid, image_id=cid)
        R = cam.pose.R
        rec.add_image_with_trivial_frame(img, pycolmap.Rigid3d(np.column_stack([R, cam.pose.t])))
    for j in range(len(X)):
        track = pycolmap.Track()
        track.add_element(1, j)
        track.add_element(2, j)
        rec.add_point3D(X[j], track, colours[j])
    (path / "sparse").mkdir(parents=True, exist_ok=True)
    rec.write_text(str(path / "sparse"))
    rows = []
    for i, cam in enumerate(cams):
        q, t = cam.pose.quat_wxyz, cam.pose.t
        rows.append({"camera": cam.name, "width": cam.intrinsics.width, "height": cam.intrinsics.height,
                     "model": "SIMPLE_DIVISION", "params": cam.intrinsics.params,
                     "qw": q[0], "qx": q[1], "qy": q[2], "qz": q[3], "tx": t[0], "ty": t[1], "tz": t[2],
                     "alpha": [1 / 25, 1 / 15][i], "beta": [0.0, 1.3][i], "fps": [25.0, 15.0][i]})
    write_table(pd.DataFrame(rows), path / "cameras.parquet", CAMERAS)
    write_table(traj, path / "trajectories.parquet", TRAJECTORIES)
    write_json({"status": "ok", "reason": "", "e_cp": {"cam0": 0.8, "cam1": 1.1}, "e_traj": {"cam0": 1.5, "cam1": 1.9}},
               path / "metrics.json")
    return path
