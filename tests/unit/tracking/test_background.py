"""Tests of webcam3d.tracking.background: the Gaussian background model and the median."""

from __future__ import annotations

import numpy as np

from webcam3d.tracking import GaussBackground, median_frames


def test_gauss_background_model():
    """GaussBackground: noise stays background, a contrasting patch is foreground, the mask
    has OpenCV's layout, a passing object leaves (almost) no trace in the mean."""
    rng = np.random.default_rng(1)
    bg = rng.integers(40, 200, (60, 80)).astype(np.uint8)
    model = GaussBackground(16.0)
    noisy = [np.clip(bg + rng.normal(0, 2, bg.shape), 0, 255).astype(np.uint8) for _ in range(60)]
    for f in noisy:
        model.apply(f, learningRate=0.05)
    mask = model.apply(noisy[0], learningRate=0.0)
    assert mask.dtype == np.uint8 and mask.shape == bg.shape and set(np.unique(mask)) <= {0, 255}
    assert (mask > 0).mean() < 0.01
    obj = noisy[1].copy()
    obj[20:30, 30:40] = 255 - obj[20:30, 30:40] // 4
    for _ in range(20):  # an object sitting for 20 frames
        m = model.apply(obj, learningRate=0.002)
    assert (m[20:30, 30:40] > 0).mean() > 0.95 and (m > 0).sum() < 1.2 * 100
    after = model.apply(noisy[2], learningRate=0.002)
    assert (after[20:30, 30:40] > 0).mean() < 0.05, "no trail once the object has gone"


def test_median_frames_equals_numpy():
    """The warm-up median: element n // 2 of each pixel's sorted values, for any n,
    the inputs untouched."""
    rng = np.random.default_rng(2)
    for n in range(1, 12):
        frames = [rng.integers(0, 256, (7, 9), dtype=np.uint8) for _ in range(n)]
        copies = [f.copy() for f in frames]
        ref = np.partition(np.stack(frames, axis=-1), n // 2, axis=-1)[..., n // 2]
        assert np.array_equal(median_frames(frames), ref), n
        assert all(np.array_equal(f, c) for f, c in zip(frames, copies))
