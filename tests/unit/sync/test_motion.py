"""Tests of webcam3d.sync.motion: motion across and along the epipolar lines."""

from __future__ import annotations

import numpy as np

from webcam3d.camera import fundamental_from_cameras
from webcam3d.sync import fit_segments, sample_segments

from .common import CONF
from .synthetic_sync import project_tracks, two_cameras


def _line_objects(direction, n, rng):
    """n objects moving at 1.5-3 m/s along a fixed horizontal direction (constant height)."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    objs = []
    for o in range(n):
        p0 = np.r_[rng.uniform(-8, 8, 2), rng.uniform(0.5, 3.0)]
        v = rng.uniform(1.5, 3.0) * rng.choice([-1, 1])
        objs.append((o, 0.0, 30.0, lambda t, p0=p0, v=v: p0 + np.outer(t, d * v)))
    return objs


def test_epipolar_motion_across_and_along():
    """Objects moving parallel to the baseline stay on their epipolar lines (no F can fix the
    offset from them): epipolar_motion measures ~0 px/s across; motion across the baseline does not."""
    from webcam3d.sync import epipolar_motion

    ca, cb = two_cameras()
    F = fundamental_from_cameras(ca, cb)
    base = cb.pose.centre - ca.pose.centre
    base[2] = 0.0  # horizontal part of the baseline (the cameras' heights differ by 3 m)
    perp = np.array([-base[1], base[0], 0.0])
    out = {}
    for name, d in (("parallel", cb.pose.centre - ca.pose.centre), ("perpendicular", perp)):
        rng = np.random.default_rng(3)
        objs = _line_objects(d, 6, rng)
        ta = project_tracks(ca, 15.0, 0.0, 450, objs, rng, noise_px=0.0)
        tb = project_tracks(cb, 15.0, 0.0, 450, objs, rng, noise_px=0.0, id_offset=100)
        sa = sample_segments(fit_segments(ta, 15.0, CONF), CONF.sample_hz)
        out[name] = epipolar_motion(sa, fit_segments(tb, 15.0, CONF), 1.0, 0.0, F, CONF)
    par, per = out["parallel"], out["perpendicular"]
    assert par["n"] > 100 and per["n"] > 100
    assert par["across_px_s"] < 0.02 * par["along_px_s"], par
    assert per["across_share"] > 0.3, per
