"""Tests of webcam3d.sync.search: the coarse and fine offset search and its rival peak."""

from __future__ import annotations

import numpy as np
import pytest

from webcam3d.sync import SyncConf


def test_rival_on_the_best_peaks_flank_is_the_same_peak(monkeypatch):
    """One broad hill of support (sigma 1 s): the coarse rival 1.2 s from the best is refined
    towards it (to 0.9 s); closer than peak_nms_s after the fine search, it is the same peak,
    and the rival is the next one outside (2.1 s)."""
    from webcam3d.sync import search

    def hill(smp, segs_b, o, rate, thr, conf, F, rng, kind, coarse=False):
        o = np.asarray(o, float)
        return 100.0 * np.exp(-0.5 * o**2), [None] * len(o)

    monkeypatch.setattr(search, "score_offsets", hill)
    conf = SyncConf(coarse_step_s=0.2, fine_step_s=0.02, peak_nms_s=1.0, n_peaks=5)
    offs = np.arange(-10.0, 10.0 + 1e-9, conf.coarse_step_s)
    r = search._search(None, None, [], offs, 1.0, conf, None, np.random.default_rng(0), "H")
    assert abs(r["offset_s"]) < 1e-6 and r["peak_score"] == pytest.approx(100.0)
    assert abs(abs(r["second_offset_s"]) - 2.1) < 1e-6
    assert r["peak_ratio"] == pytest.approx(np.exp(0.5 * 2.1**2), rel=1e-6)
