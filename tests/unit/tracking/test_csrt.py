"""Tests of webcam3d.tracking.csrt: the CSRT tracker on a large slow object."""

from __future__ import annotations

from webcam3d.evaluation.tracking import evaluate
from webcam3d.tracking import track_video

from .helpers import FAST, make_video


def test_csrt_tracks_large_slow_object(tmp_path):
    p = tmp_path / "ship.mp4"
    objs = [{"p0": (40.0, 80.0), "v": (1.2, 0.0), "r": 14, "colour": 230, "frames": (0, 79)}]
    gt = make_video(p, objects=objs)
    tracks, info = track_video(p, {"preset": "csrt"} | FAST, progress=False)
    assert info["status"] == "ok", info["reason"]
    m = evaluate(tracks, gt, 20.0)
    assert m["recall"] == 1.0 and m["precision"] >= 0.9
    assert m["median_error_px"] < 3.0
