"""Tests of webcam3d.sync.inputs: the two-view undistortion and the static homography."""

from __future__ import annotations

import numpy as np

from webcam3d.sync import SyncConf, static_homography

from .common import _two_view_record, ground_homography
from .synthetic_sync import two_cameras


def test_two_view_undistortion_convention():
    """The two-view k_pix map equals the true camera's undistort_pixels whatever the focal guess."""
    from webcam3d.camera import Camera, Intrinsics
    from webcam3d.sync import two_view_undistortion

    ca0, cb0 = two_cameras()
    ca = Camera("cam0", Intrinsics.centred(1280, 720, 900.0, k=-0.35), ca0.pose)
    cb = Camera("cam1", Intrinsics.centred(1280, 720, 1100.0, k=-0.2), cb0.pose)
    rec = _two_view_record(ca, cb)
    ia, ib, F, note = two_view_undistortion(rec, ((1280, 720), (1280, 720)))
    assert ia is not None and "two-view" in note and F.shape == (3, 3)
    uv = np.random.default_rng(0).uniform([0, 0], [1280, 720], (200, 2))
    np.testing.assert_allclose(ia.undistort_pixels(uv), ca.intrinsics.undistort_pixels(uv), atol=1e-9)
    np.testing.assert_allclose(ib.undistort_pixels(uv), cb.intrinsics.undistort_pixels(uv), atol=1e-9)
    assert ia.f == 640.0  # focal guess: the scale, since the record's focal is missing
    # with a focal in the record, the same map
    ia2, *_ = two_view_undistortion(rec | {"f_a": 1500.0}, ((1280, 720), (1280, 720)))
    assert ia2.f == 1500.0
    np.testing.assert_allclose(ia2.undistort_pixels(uv), ca.intrinsics.undistort_pixels(uv), atol=1e-9)
    # unusable records: None and a reason
    for bad in (rec | {"n_inliers": 12}, rec | {"F": None}, {k: v for k, v in rec.items() if k != "k_pix_b"},
                rec | {"k_pix_a": float("nan")}, None):
        out = two_view_undistortion(bad, ((1280, 720), (1280, 720)))
        assert out[0] is None and isinstance(out[3], str) and out[3]


def test_two_view_planar_scene_keeps_only_distortion():
    """A nearly planar static scene (homography fraction above the calibration's limit): the
    two-view F is ill-conditioned, so only the undistortion is used."""
    from webcam3d.sync import two_view_undistortion

    ca, cb = two_cameras()
    rec = _two_view_record(ca, cb) | {"homography_fraction": 0.99, "conf": {"max_homography_fraction": 0.85}}
    ia, ib, F, note = two_view_undistortion(rec, ((1280, 720), (1280, 720)))
    assert ia is not None and ib is not None and F is None and "ill-conditioned" in note
    ia, ib, F, note = two_view_undistortion(rec | {"homography_fraction": 0.5}, ((1280, 720), (1280, 720)))
    assert F is not None


def test_static_homography_threshold():
    ca, cb = two_cameras()
    H = ground_homography(ca, cb)
    rng = np.random.default_rng(0)
    xa = rng.uniform(100, 1100, (60, 2))
    h = np.column_stack([xa, np.ones(60)]) @ H.T
    xb = h[:, :2] / h[:, 2:]
    H2, n, note = static_homography(xa, xb, SyncConf())
    assert n == 60 and np.allclose(H2 / H2[2, 2], H / H[2, 2], atol=1e-6)
    H3, n3, note3 = static_homography(xa[:10], xb[:10], SyncConf())
    assert H3 is None and "< 30" in note3
