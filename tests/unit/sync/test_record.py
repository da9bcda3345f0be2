"""Tests of webcam3d.sync.record: the rate held at nominal only when it is not significant."""

from __future__ import annotations

from webcam3d.camera import fundamental_from_cameras
from webcam3d.sync import SyncConf, sync_pair

from .synthetic_sync import scene, two_cameras

CONF = SyncConf(search_range_s=60.0, check_static=False)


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
