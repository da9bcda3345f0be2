"""Tests of webcam3d.sync.samples: segments, samples and the grid correspondences."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from webcam3d.sync import SyncConf, fit_segments, sample_segments

from .common import CONF


def test_fit_segments_shapes_and_errors(data):
    ta, _, fa, _, _ = data
    segs = fit_segments(ta, fa, CONF)
    assert len(segs) >= ta.track_id.nunique() - 1
    s = sample_segments(segs, 5.0)
    assert s.xy.shape == (len(s.t), 2) and len(s.seg) == len(s.t)
    with pytest.raises(ValueError):
        fit_segments(ta, 0.0, CONF)
    # gaps split tracks
    one = ta[ta.track_id == ta.track_id.iloc[0]]
    gap = pd.concat([one.iloc[: len(one) // 3], one.iloc[2 * len(one) // 3:]])
    assert len(fit_segments(gap, fa, SyncConf(max_gap_s=0.5, min_track_s=0.5))) == 2


def test_correspondences_per_offset_equals_correspondences(data_few):
    """The chunked grid version returns exactly the rows of `correspondences` at every offset."""
    from webcam3d.sync import correspondences
    from webcam3d.sync.samples import _correspondences_per_offset

    ta, tb, fa, fb, _ = data_few
    sa = sample_segments(fit_segments(ta, fa, CONF), CONF.sample_hz)
    sb = fit_segments(tb, fb, CONF)
    offs = np.arange(-150, 151) * 0.2
    n = 0
    for j, i, k, xb in _correspondences_per_offset(sa, sb, offs, 1.0002, chunk=37):
        i2, k2, x2 = correspondences(sa, sb, 1.0002, offs[j])
        assert np.array_equal(i, i2) and np.array_equal(k, k2) and np.array_equal(xb, x2)
        n += 1
    assert n == len(offs)


def test_grid_correspondences_min_rows_drops_short_pairs_only(data_few):
    """min_rows keeps exactly the rows of (offset, segment a, segment b) triples with >= min_rows rows."""
    from webcam3d.sync.samples import _grid_correspondences

    ta, tb, fa, fb, _ = data_few
    sa = sample_segments(fit_segments(ta, fa, CONF), 1.0)
    sb = fit_segments(tb, fb, CONF)
    offs = np.arange(-100, 101) * 0.2
    full = {kb: (i, j, x) for kb, i, j, x in _grid_correspondences(sa, sb, offs, 1.0)}
    some_dropped = False
    for kb, i, j, x in _grid_correspondences(sa, sb, offs, 1.0, min_rows=5):
        i0, j0, x0 = full[kb]
        _, inv, cnt = np.unique(j0 * 1000 + sa.seg[i0], return_inverse=True, return_counts=True)
        m = cnt[inv] >= 5
        some_dropped |= not m.all()
        assert np.array_equal(i, i0[m]) and np.array_equal(j, j0[m]) and np.array_equal(x, x0[m])
    assert some_dropped
