"""Tests of the plane + parallax model of webcam3d.sync (static homography known, epipole free)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_sync import scene, two_cameras  # noqa: E402

from webcam3d.camera import fundamental_from_cameras  # noqa: E402
from webcam3d.sync import (  # noqa: E402
    SyncConf,
    _epipole_terms,
    _sampson_epipole,
    homography_dlt,
    parallax_F,
    sampson_signed,
    static_homography,
    sync_pair,
)

CONF = SyncConf(search_range_s=60.0, check_static=False)


def ground_homography(ca, cb, z: float = 0.0):
    """Homography x_b ~ H x_a induced by the plane Z = z (exact, from projected grid points)."""
    g = np.stack(np.meshgrid(np.linspace(-15, 15, 7), np.linspace(-15, 15, 7)), -1).reshape(-1, 2)
    X = np.column_stack([g, np.full(len(g), z)])
    ua, _ = ca.project(X)
    ub, _ = cb.project(X)
    return homography_dlt(ua, ub)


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
    np.testing.assert_allclose(d, np.abs(sampson_signed(parallax_F(e, H), xa, xb)), rtol=1e-9)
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


def test_rate_held_at_nominal_only_when_insignificant():
    """A rate consistent with the nominal fps ratio is held at it (exactly); a real clock drift of
    0.3 % (nominal fps given wrong) is kept free and measured."""
    ta, tb, fa, fb, truth = scene(seed=2, n_common=6, n_extra=1, offset_s=7.3, duration=90.0)
    ca, cb = two_cameras()
    F = fundamental_from_cameras(ca, cb)
    r = sync_pair(ta, tb, fa, fb, CONF, F=F)
    assert r["status"] == "ok" and r["rate_held_nominal"] and r["rate"] == 1.0
    assert r["rate_free_fit"]["sigma_rate"] > 0
    r2 = sync_pair(ta, tb, fa, fb * 1.003, CONF, F=F)  # b's true rate is 0.3 % below the nominal one
    assert r2["status"] == "ok" and not r2["rate_held_nominal"]
    assert abs(r2["rate"] * 1.003 - 1.0) < 2e-4


def test_epipole_columns_equal_the_stacked_terms():
    """_epipole_columns / _sampson_epipole_columns: the same numbers as _epipole_terms / _sampson_epipole."""
    from webcam3d.sync import _epipole_columns, _sampson_epipole_columns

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


def test_homographies_dlt_equals_homography_dlt_per_set():
    """The batched DLT gives homography_dlt's result for every set (sizes 4..59, noise, one
    degenerate set: invalid exactly where homography_dlt returns None)."""
    from webcam3d.camera import apply_homography
    from webcam3d.sync import homographies_dlt

    rng = np.random.default_rng(0)
    xas, xbs, ref = [], [], []
    for q in range(30):
        n = int(rng.integers(4, 60))
        xa = rng.uniform(0, 1000, (n, 2))
        Ht = np.array([[1.1, 0.05, 20.0], [-0.03, 0.95, -10.0], [1e-4 * q, -2e-4, 1.0]])
        xb = apply_homography(Ht, xa) + rng.normal(0, 0.5 * (q % 3), (n, 2))
        if q == 5:
            xa[:] = xa[0]  # all points equal: degenerate
        xas.append(xa)
        xbs.append(xb)
        ref.append(homography_dlt(xa, xb))
    Hs, ok = homographies_dlt(xas, xbs)
    assert Hs.shape == (30, 3, 3) and ok.sum() == 29 and not ok[5]
    for q in range(30):
        assert (ref[q] is None) == (not ok[q])
        if ok[q]:
            assert np.allclose(Hs[q], ref[q], rtol=1e-8, atol=1e-10)
    H3, ok3 = homographies_dlt([xas[0][:3]], [xbs[0][:3]])  # < 4 points: invalid
    assert not ok3[0]
