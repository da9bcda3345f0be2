import numpy as np
import pytest

import cv2  # noqa: F401  (numpy/cv2 before pycolmap)
import pycolmap

from webcam3d.camera import (
    Camera,
    Intrinsics,
    Pose,
    distort_normalized,
    fundamental_from_cameras,
    ray_angle_error_deg,
    sampson_distance,
    undistort_normalized,
)


@pytest.mark.parametrize("k", [-0.5, -0.1, 0.0, 0.05])
def test_distort_undistort_roundtrip(k):
    rng = np.random.default_rng(0)
    xd = rng.uniform(-0.8, 0.8, (200, 2))
    xu = undistort_normalized(xd, k)
    np.testing.assert_allclose(distort_normalized(xu, k), xd, atol=1e-12)


def test_matches_pycolmap_simple_division():
    intr = Intrinsics(1280, 720, 900.0, 640.0, 360.0, -0.4)
    cam = pycolmap.Camera(model="SIMPLE_DIVISION", width=1280, height=720, params=intr.params)
    rng = np.random.default_rng(1)
    uv = rng.uniform([0, 0], [1280, 720], (100, 2))
    np.testing.assert_allclose(intr.pixels_to_normalized(uv), cam.cam_from_img(uv), atol=1e-9)
    xyz = np.column_stack([intr.pixels_to_normalized(uv), np.ones(100)])
    np.testing.assert_allclose(intr.normalized_to_pixels(xyz[:, :2]), cam.img_from_cam(xyz), atol=1e-6)


def test_pose_conventions():
    pose = Pose.look_at([10.0, 0, 2], [0, 0, 0])
    np.testing.assert_allclose(pose.centre, [10, 0, 2], atol=1e-12)
    assert pose.transform(np.zeros((1, 3)))[0, 2] > 0  # target in front
    q = pose.quat_wxyz
    back = Pose.from_quat_wxyz(q, pose.t)
    np.testing.assert_allclose(back.R, pose.R, atol=1e-12)
    ident = pose.compose(pose.inverse())
    np.testing.assert_allclose(ident.R, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(ident.t, 0, atol=1e-12)
    with pytest.raises(ValueError):
        Pose.look_at([0, 0, 5], [0, 0, 0])


def _two_cameras():
    ia = Intrinsics.centred(640, 480, 500, -0.2)
    ib = Intrinsics.centred(800, 600, 700, -0.05)
    a = Camera("a", ia, Pose.look_at([-5, -20, 3], [0, 0, 1]))
    b = Camera("b", ib, Pose.look_at([8, -18, 4], [0, 0, 1]))
    return a, b


def test_fundamental_and_sampson_zero_on_true_correspondences():
    a, b = _two_cameras()
    rng = np.random.default_rng(2)
    X = rng.uniform([-3, -3, 0], [3, 3, 3], (50, 3))
    ua, _ = a.project(X)
    ub, _ = b.project(X)
    F = fundamental_from_cameras(a, b)
    d = sampson_distance(F, a.intrinsics.undistort_pixels(ua), b.intrinsics.undistort_pixels(ub))
    assert d.max() < 1e-6
    # swapping the cameras transposes F
    F2 = fundamental_from_cameras(b, a)
    assert min(np.abs(F2 - F.T).max(), np.abs(F2 + F.T).max()) < 1e-9
    # a wrong correspondence is far from its epipolar line
    assert sampson_distance(F, a.intrinsics.undistort_pixels(ua[:1]), b.intrinsics.undistort_pixels(ub[1:2]) + 30)[0] > 1


def test_projection_behind_camera_is_nan():
    a, _ = _two_cameras()
    uv, z = a.project(np.array([a.pose.centre - 10 * a.pose.R[2]]))
    assert z[0] < 0 and np.isnan(uv).all()


def test_ray_angle_error():
    i = Intrinsics.centred(640, 480, 500, -0.2)
    assert ray_angle_error_deg(i, i) < 1e-9
    j = Intrinsics.centred(640, 480, 550, -0.2)
    assert ray_angle_error_deg(j, i) > 0.5
