"""Tests of webcam3d.sync.associate: per-sample association, track pairs and their reporting bound."""

from __future__ import annotations

import numpy as np
import pytest

from webcam3d.camera import fundamental_from_cameras
from webcam3d.sync import SyncConf, fit_segments, sample_segments

from .common import CONF
from .synthetic_sync import two_cameras


def test_associate_is_the_best_candidate_per_sample(data_few):
    """_associate (with and without `allowed`) returns, per sample of a, the smallest-distance
    candidate of `correspondences` (first in row order on ties), in ascending sample order."""
    from webcam3d.sync import correspondences, model_distance
    from webcam3d.sync.associate import _associate

    ta, tb, fa, fb, _ = data_few
    sa = sample_segments(fit_segments(ta, fa, CONF), CONF.sample_hz)
    sb = fit_segments(tb, fb, CONF)
    ca, cb = two_cameras()
    F = fundamental_from_cameras(ca, cb)
    tracks_a, tracks_b = np.unique(sa.track), sorted({s.track_id for s in sb})
    allowed = {(int(tracks_a[0]), int(tracks_b[0])), (int(tracks_a[1]), int(tracks_b[1]))}
    for al in (None, allowed):
        i, k, xb, d = _associate(sa, sb, 1.0, -23.71, F, "F", al)
        i0, k0, x0 = correspondences(sa, sb, 1.0, -23.71)
        tid = np.array([s.track_id for s in sb])
        if al is not None:
            keep = np.array([(int(sa.track[a]), int(tid[b])) in al for a, b in zip(i0, k0)], bool)
            i0, k0, x0 = i0[keep], k0[keep], x0[keep]
        d0 = model_distance("F", F, sa.xy[i0], x0)
        assert np.array_equal(i, np.unique(i0))
        for n_, s in enumerate(i):
            m = np.flatnonzero(i0 == s)
            assert k[n_] == k0[m[np.argmin(d0[m])]] and d[n_] == d0[m].min()


def test_pair_median_max_same_gaussian_multiple_for_both_residual_kinds():
    """2-D transfer residuals keep pair_median_sigmas * sigma; 1-D Sampson residuals get the same
    multiple of their Gaussian expected median (0.6745 vs 1.1774 sigma); floor 0.5 px; no sigma:
    the inlier threshold."""
    from webcam3d.sync import pair_median_max

    c = SyncConf(pair_median_sigmas=3.0)
    assert pair_median_max(c, 1.0, 2) == pytest.approx(3.0)
    assert pair_median_max(c, 1.0, 1) == pytest.approx(3.0 * 0.6745 / 1.1774)
    assert pair_median_max(c, 0.01, 1) == 0.5
    assert pair_median_max(c, float("nan"), 1) == c.inlier_px
    # Gaussian noise: the median |r| of 1-D and the median norm of 2-D residuals sit at the same
    # fraction of their bound
    rng = np.random.default_rng(0)
    m1 = np.median(np.abs(rng.normal(0, 1, 200000)))
    m2 = np.median(np.linalg.norm(rng.normal(0, 1, (200000, 2)), axis=1))
    assert m1 / pair_median_max(c, 1.0, 1) == pytest.approx(m2 / pair_median_max(c, 1.0, 2), rel=0.01)


def test_reported_pairs_drop_only_high_median_pairs():
    from webcam3d.sync import reported_pairs

    rows = [dict(track_a=1, track_b=2, median_px=0.3), dict(track_a=3, track_b=4, median_px=0.9),
            dict(track_a=5, track_b=6, median_px=1.6)]
    c = SyncConf(pair_median_sigmas=3.0)
    got = reported_pairs(rows, c, 0.5, 1)  # bound 0.859 px
    assert [r["track_a"] for r in got] == [1]
    assert [r["track_a"] for r in reported_pairs(rows, c, 0.5, 2)] == [1, 3]  # bound 1.5 px
    assert reported_pairs([], c, 0.5, 1) == []
