"""A tiny twin spec and a pycolmap reference projection shared by the synth tests."""

from __future__ import annotations

import dataclasses

import numpy as np
import cv2  # noqa: F401 (loaded before pycolmap)
import pycolmap

from webcam3d.synth import CameraSpec, ObjectGroup, SkySpec, Surface, TwinSpec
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


def colmap_project(rec: dict, X: np.ndarray) -> np.ndarray:
    """Project world points through pycolmap's camera and pose built from a cameras.json record."""
    cam = pycolmap.Camera(model=rec["model"], width=rec["width"], height=rec["height"], params=rec["params"])
    p = rec["cam_from_world"]
    pose = pycolmap.Rigid3d(pycolmap.Rotation3d(np.array([p["qx"], p["qy"], p["qz"], p["qw"]])), np.array([p["tx"], p["ty"], p["tz"]]))
    return cam.img_from_cam(pose * np.asarray(X, float))
