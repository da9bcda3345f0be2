"""Tests of the geometry webcam3d.sync.scoring relies on: the signed Sampson distance of its
model_distance and the batched DLT of its track-pair homography hypotheses."""

from __future__ import annotations

import numpy as np

from webcam3d.geometry import homography_dlt, sampson


def test_signed_sampson_matches_camera():
    from webcam3d.camera import sampson_distance

    rng = np.random.default_rng(0)
    F = rng.normal(size=(3, 3))
    xa, xb = rng.uniform(0, 500, (20, 2)), rng.uniform(0, 500, (20, 2))
    np.testing.assert_allclose(np.abs(sampson(F, xa, xb)), sampson_distance(F, xa, xb), rtol=1e-10)


def test_homographies_dlt_equals_homography_dlt_per_set():
    """The batched DLT gives homography_dlt's result for every set (sizes 4..59, noise, one
    degenerate set: invalid exactly where homography_dlt returns None)."""
    from webcam3d.camera import apply_homography
    from webcam3d.geometry import homographies_dlt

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
