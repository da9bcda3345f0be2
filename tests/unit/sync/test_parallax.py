"""Tests of the plane + parallax model of webcam3d.sync.parallax (static homography known, epipole free)."""

from __future__ import annotations

import numpy as np
import pytest

from webcam3d.camera import fundamental_from_cameras
from webcam3d.geometry import sampson
from webcam3d.sync import SyncConf, parallax_F, sync_pair
from webcam3d.sync.parallax import _epipole_terms, _sampson_epipole

from .common import ground_homography
from .synthetic_sync import scene, two_cameras

CONF = SyncConf(search_range_s=60.0, check_static=False)


def true_epipole(ca, cb):
    """Epipole in b: projection of a's centre, homogeneous [3]."""
    c = ca.pose.centre
    x = cb.intrinsics.K @ (cb.pose.R @ c + cb.pose.t)
    return x / np.linalg.norm(x)


def test_parallax_F_is_the_true_F():
    """Convention: [e_b]_x H of any plane equals F of the cameras (x_b^T F x_a = 0), up to scale."""
    ca, cb = two_cameras()
    F = fundamental_from_cameras(ca, cb)
    F = F / np.linalg.norm(F)
    for z in (0.0, 0.9, 5.0):
        Fp = parallax_F(true_epipole(ca, cb), ground_homography(ca, cb, z))
        assert min(np.abs(Fp - F).max(), np.abs(Fp + F).max()) < 1e-6


def test_epipole_terms_match_sampson():
    rng = np.random.default_rng(0)
    H = np.array([[1.1, 0.05, 20.0], [-0.03, 0.95, -10.0], [1e-4, -2e-4, 1.0]])
    xa, xb = rng.uniform(0, 1000, (40, 2)), rng.uniform(0, 1000, (40, 2))
    e = np.array([300.0, -200.0, 1.0])
    L, Q = _epipole_terms(np.column_stack([xa, np.ones(40)]) @ H.T, xb, H)
    d = _sampson_epipole(np.tile(e, (40, 1)), L, Q)
    assert d.shape == (40,)
    np.testing.assert_allclose(d, np.abs(sampson(parallax_F(e, H), xa, xb)), rtol=1e-9)
    assert np.isinf(_sampson_epipole(np.full((40, 3), np.nan), L, Q)).all()


@pytest.fixture(scope="module")
def data():
    return scene(seed=1, n_common=8, n_extra=3, offset_s=-11.37, duration=90.0)


def test_sync_with_static_homography(data):
    """Walkers at 0.9 m above a ground plane whose homography is known: the plane + parallax
    model finds the offset (sub-frame), the epipole and only true track pairs."""
    ta, tb, fa, fb, truth = data
    ca, cb = two_cameras()
    r = sync_pair(ta, tb, fa, fb, CONF, H_static=ground_homography(ca, cb), names=("cam0", "cam1"))
    assert r["status"] == "ok", r["reason"]
    assert r["model"] == "P" and r["F_source"].startswith("static homography")
    f = np.arange(0, 1500)
    err = np.abs(r["a"] * f + r["b"] - (truth["a"] * f + truth["b"]))
    assert err.max() < 0.3, err.max()
    e = np.asarray(r["epipole_b"], float)
    et = true_epipole(ca, cb)
    assert min(np.linalg.norm(e / np.linalg.norm(e) - et), np.linalg.norm(e / np.linalg.norm(e) + et)) < 1e-2
    got = {(p["track_a"], p["track_b"]) for p in r["track_pairs"]}
    assert got and got <= set(truth["common"])
    F = np.asarray(r["F"], float)  # the record's F is [e]_x H (downstream reads F)
    assert np.allclose(F, parallax_F(e, ground_homography(ca, cb)), atol=1e-9)


def test_epipole_columns_equal_the_stacked_terms():
    """_epipole_columns / _sampson_epipole_columns: the same numbers as _epipole_terms / _sampson_epipole."""
    from webcam3d.sync.parallax import _epipole_columns, _sampson_epipole_columns

    rng = np.random.default_rng(1)
    H = np.array([[1.1, 0.05, 20.0], [-0.03, 0.95, -10.0], [1e-4, -2e-4, 1.0]])
    xa, xb = rng.uniform(0, 1000, (50, 2)), rng.uniform(0, 1000, (50, 2))
    y = np.column_stack([xa, np.ones(50)]) @ H.T
    L, Q = _epipole_terms(y, xb, H)
    cols = _epipole_columns(y[:, 0], y[:, 1], y[:, 2], xb[:, 0], xb[:, 1], H)
    assert np.array_equal(np.column_stack(cols[:3]), L) and np.array_equal(np.column_stack(cols[3:]), Q)
    E = rng.normal(size=(50, 3))
    num, den = _sampson_epipole_columns(E[:, 0], E[:, 1], E[:, 2], cols)
    assert np.allclose(np.abs(num) / np.sqrt(den), _sampson_epipole(E, L, Q), rtol=1e-12)
