"""Tests of webcam3d.tracking.decode: luma input, the decode-only probe, worker threads."""

from __future__ import annotations

import pandas as pd
import pytest

from webcam3d.tracking import Stage, TrackerConf, luma_mapping, track_video

from .helpers import FAST, make_video


def test_stage_order_errors_pause_and_close():
    """Stage yields fn(item) in order; an exception in the worker reaches the consumer;
    holding its lock stops the worker; close() ends the thread early."""
    assert list(Stage(range(50), lambda x: x * x, depth=3)) == [x * x for x in range(50)]
    assert list(Stage(iter(range(5)))) == list(range(5))

    def boom(x):
        if x == 7:
            raise RuntimeError("bad frame 7")
        return x

    got = []
    with pytest.raises(RuntimeError, match="bad frame 7"):
        for x in Stage(range(20), boom):
            got.append(x)
    assert got == list(range(7))
    done = []
    st = Stage(range(1000), lambda x: done.append(x) or x, depth=2)
    assert next(st) == 0
    with st.lock:
        n = len(done)
        import time

        time.sleep(0.05)
        assert len(done) == n  # paused
    st.close()
    assert not st.thread.is_alive() and len(done) < 1000


def test_luma_mapping_and_auto_opening(two_discs):
    path, _ = two_discs
    m = luma_mapping(path)
    assert m is not None and 0.8 < m[0] < 1.4  # mp4v: limited-range luma
    _, info = track_video(path, FAST, progress=False)
    assert info["decoded_as"] == "luma" and info["open_px_used"] in (0, 1)
    _, info_bgr = track_video(path, FAST | {"decode_gray": False}, progress=False)
    assert info_bgr["decoded_as"] == "bgr" and info_bgr["n_tracks"] == info["n_tracks"]


def test_throughput_info(two_discs):
    path, _ = two_discs
    _, info = track_video(path, {"warmup_frames": 30, "decode_probe_frames": 80}, progress=False)
    assert info["decode_fps"] > 0 and info["fps"] > 0
    assert info["fps_ratio"] == pytest.approx(info["fps"] / info["decode_fps"])
    assert info["seconds"] > 0


@pytest.mark.parametrize("extra", [{}, {"segment_every": 2}, {"detect_every": 2}, {"refine": False}])
@pytest.mark.parametrize("threads", [2, 3])
def test_threads_give_identical_tracks(two_discs, threads, extra):
    """The pipelined loop (decoding and segmentation in worker threads) gives exactly the
    single-thread tracks; info reports the threads used and each thread's CPU time."""
    path, _ = two_discs
    one, info1 = track_video(path, FAST | extra, progress=False)
    many, info = track_video(path, FAST | extra | {"threads": threads}, progress=False)
    assert info1["status"] == info["status"] == "ok" and len(one)
    pd.testing.assert_frame_equal(one, many)
    assert info1["threads"] == 1 and info["threads"] == threads and info["segment_ahead"]
    assert info["decode_ahead"] == (threads == 3)
    assert len(info["thread_cpu_seconds"]) == threads and all(t >= 0 for t in info["thread_cpu_seconds"])
    assert len(info1["thread_cpu_seconds"]) == 1
    # the worker segments exactly the frames the single thread segments
    n_proc = 80 // extra.get("detect_every", 1)
    expect = n_proc // extra.get("segment_every", 1)
    assert info1["n_segmented"] == info["n_segmented"] == expect


def test_threads_capped_and_checked(two_discs):
    path, _ = two_discs
    _, info = track_video(path, FAST | {"threads": 3}, progress=False, max_threads=1)
    assert info["threads"] == 1 and not info["segment_ahead"] and not info["decode_ahead"]
    _, info = track_video(path, FAST | {"threads": 3, "decode_probe_frames": 50}, progress=False, max_threads=2)
    assert info["threads"] == 2 and info["probe_frames"] == 50 and info["probe_decode_threads"] >= 1
    assert info["busiest_thread_ratio"] > 0
    for bad in (0, 4):
        with pytest.raises(ValueError, match="threads"):
            TrackerConf(threads=bad)


def test_failures_with_threads(tmp_path):
    """Too few frames and no motion give the same failed, empty results with threads."""
    p = tmp_path / "short.mp4"
    make_video(p, n_frames=4)
    tracks, info = track_video(p, FAST | {"threads": 3}, progress=False)
    assert info["status"] == "failed" and "frames" in info["reason"] and tracks.empty
    p = tmp_path / "static.mp4"
    make_video(p, objects=[], n_frames=40)
    tracks, info = track_video(p, FAST | {"threads": 2}, progress=False)
    assert info["status"] == "failed" and "no moving objects" in info["reason"] and tracks.empty
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"not a video at all")
    tracks, info = track_video(bad, FAST | {"threads": 3}, progress=False)
    assert info["status"] == "failed" and str(bad) in info["reason"] and tracks.empty
