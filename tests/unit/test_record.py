"""Recorder tests against a local MJPEG-over-HTTP server (127.0.0.1, started by the test)."""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from mjpeg_server import MJPEGServer, decode_number, encode_number  # noqa: E402

from webcam3d.io import InputError, read_json, write_video  # noqa: E402
from webcam3d.record import RecordConf, initial_offset, record, redact_url, time_model, validate_url  # noqa: E402

FAST = dict(reconnect_wait_s=0.3, open_timeout_s=2.0, read_timeout_s=2.0)


def decoded_numbers(rec: Path) -> dict[int, list[int]]:
    """segment index -> frame numbers decoded from that mp4 segment."""
    out = {}
    for f in sorted((rec / "segments").glob("seg_*.mp4")):
        cap = cv2.VideoCapture(str(f))
        nums = []
        for _ in range(100000):
            ok, img = cap.read()
            if not ok:
                break
            nums.append(decode_number(img))
        cap.release()
        out[int(f.stem.split("_")[1])] = nums
    return out


def test_number_code_roundtrip():
    for n in (0, 1, 77, 4095, 65535):
        assert decode_number(encode_number(n)) == n


def test_record_survives_server_restart(tmp_path):
    srv = MJPEGServer(fps=20).start()
    events = {}

    def restart():
        time.sleep(1.8)
        srv.stop()
        events["down"] = time.time()
        time.sleep(1.0)
        srv.start()
        events["up"] = time.time()

    th = threading.Thread(target=restart)
    th.start()
    try:
        rec = record(srv.url, tmp_path / "rec", RecordConf(duration_s=4.5, segment_s=1.0, **FAST))
    finally:
        th.join()
        srv.stop()
    meta = read_json(rec / "recording.json")
    ts = pd.read_parquet(rec / "timestamps.parquet")
    assert meta["status"] == "ok" and meta["reconnects"] >= 1
    assert set(ts.connection) == {0, 1}, "frames from before and after the restart"
    # every segment is a complete, readable mp4 whose frame count matches the table
    nums = decoded_numbers(rec)
    for seg, group in ts.groupby("segment"):
        assert len(nums[seg]) == len(group), f"segment {seg}: mp4 and timestamp table disagree"
        assert list(group.frame) == list(range(len(group)))
    got = [n for seg in sorted(nums) for n in nums[seg]]
    # no frame the recorder received is lost: what was written is exactly the prefix of what
    # the server sent, in order, across segment rotations and the reconnect
    assert len(got) == len(ts) >= 40
    assert got == srv.sent[: len(got)]
    # the reconnect starts a new segment; wall times increase strictly
    first = ts.groupby("connection").segment.min()
    last = ts.groupby("connection").segment.max()
    assert first[1] > last[0]
    assert np.all(np.diff(ts.wall_time.to_numpy()) > 0)
    assert list(ts["index"]) == list(range(len(ts)))
    # the gap in wall time shows the 1 s outage (10 frame intervals at 20 fps; frames buffered
    # before the drop are stamped when read, so on a loaded machine the gap shrinks: 0.76 s seen)
    gap = np.diff(ts.wall_time.to_numpy()).max()
    assert gap >= 0.5
    alpha, _ = time_model(rec)
    assert 1 / 20 * 0.8 < np.median(np.diff(ts.wall_time)) < 1 / 20 * 1.25
    assert alpha > 0


def test_two_recordings_started_together_give_offset(tmp_path):
    a, b = MJPEGServer(fps=15).start(), MJPEGServer(fps=15).start()
    outs = {}

    def go(name, srv, delay):
        time.sleep(delay)
        outs[name] = record(srv.url, tmp_path / name, RecordConf(duration_s=1.5, **FAST))

    threads = [threading.Thread(target=go, args=("a", a, 0.0)), threading.Thread(target=go, args=("b", b, 0.5))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    a.stop()
    b.stop()
    off = initial_offset(outs["a"], outs["b"])
    assert 0.3 < off < 0.8, off  # b started 0.5 s later
    assert initial_offset(outs["b"], outs["a"]) == pytest.approx(-off)


def test_record_file_url(tmp_path):
    frames = [encode_number(n) for n in range(12)]
    video = tmp_path / "in.mp4"
    write_video(video, frames, fps=30, size=(frames[0].shape[1], frames[0].shape[0]))
    rec = record(video.resolve().as_uri(), tmp_path / "rec", RecordConf(duration_s=5, segment_s=0.2))
    ts = pd.read_parquet(rec / "timestamps.parquet")
    assert len(ts) == 12
    d = decoded_numbers(rec)
    assert [n for s in sorted(d) for n in d[s]] == list(range(12))
    assert ts.segment.nunique() >= 2  # 0.4 s of real-time playback in 0.2 s segments
    assert video.is_file()  # input untouched


def test_refuses_to_overwrite_a_recording(tmp_path):
    frames = [encode_number(n) for n in range(3)]
    video = tmp_path / "in.mp4"
    write_video(video, frames, fps=30, size=(frames[0].shape[1], frames[0].shape[0]))
    record(video.as_uri(), tmp_path / "rec", RecordConf(duration_s=1))
    with pytest.raises(FileExistsError, match="already holds a recording"):
        record(video.as_uri(), tmp_path / "rec", RecordConf(duration_s=1))


def test_unreachable_stream_fails_with_status(tmp_path):
    srv = MJPEGServer().start()
    url = srv.url
    srv.stop()  # nothing listens on that port now
    rec = record(url, tmp_path / "rec", RecordConf(duration_s=1.0, **FAST))
    meta = read_json(rec / "recording.json")
    assert meta["status"] == "failed" and "cannot open stream" in meta["reason"]
    assert meta["frames"] == 0


@pytest.mark.parametrize(
    "url,msg",
    [
        ("ftp://example.com/x.mp4", "unsupported URL scheme 'ftp'"),
        ("/tmp/video.mp4", "unsupported URL scheme '(none)'"),
        ("C:/video.mp4", "file:///absolute/path"),
        ("http:///nohost", "no host"),
        ("http://example.com/a b", "whitespace"),
        ("http://x/;rm%20-rf%20~&$(id)", None),  # odd but harmless: it is never given to a shell
        ("", "empty"),
        ("file:///does/not/exist.mp4", "does not exist"),
        ("concat:a.mp4|b.mp4", "unsupported URL scheme"),
    ],
)
def test_validate_url(url, msg):
    if msg is None:
        assert validate_url(url) == url
    else:
        with pytest.raises(InputError, match=msg.replace("(", r"\(").replace(")", r"\)")):
            validate_url(url)


def test_redact_url():
    assert redact_url("rtsp://user:secret@cam.example:554/live") == "rtsp://cam.example:554/live"
    assert redact_url("http://cam/x") == "http://cam/x"


def test_conf_errors():
    with pytest.raises(ValueError, match="duration"):
        RecordConf(duration_s=0)
    with pytest.raises(ValueError, match="segment"):
        RecordConf(duration_s=1, segment_s=-1)


def test_cli_record_bad_url_one_line(capsys):
    from webcam3d.cli import main

    assert main(["record", "ftp://cam.example/live", "--duration", "1", "--out", "/nonexistent/x"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("webcam3d: error:") and "ftp" in err
