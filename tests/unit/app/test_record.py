"""Recorder tests against a local MJPEG-over-HTTP server (127.0.0.1, started by the test)."""

from __future__ import annotations

import os
import signal
import subprocess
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

from webcam3d.app.record import (  # noqa: E402
    RecordConf,
    initial_offset,
    read_recording,
    read_timestamps_csv,
    record,
    time_model,
)
from webcam3d.frames import FramesConf, sample_video  # noqa: E402
from webcam3d.io import read_json, video_info, write_video  # noqa: E402

FAST = dict(reconnect_wait_s=0.3, open_timeout_s=2.0, read_timeout_s=2.0)


def decoded_numbers(rec: Path) -> dict[int, list[int]]:
    """segment index -> frame numbers decoded from that segment."""
    out = {}
    for f in sorted((rec / "segments").glob("seg_*.mjpeg")):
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
    # every segment is a complete, readable video whose frame count matches the table
    nums = decoded_numbers(rec)
    for seg, group in ts.groupby("segment"):
        assert len(nums[seg]) == len(group), f"segment {seg}: video and timestamp table disagree"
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


def test_conf_errors():
    with pytest.raises(ValueError, match="duration"):
        RecordConf(duration_s=0)
    with pytest.raises(ValueError, match="segment"):
        RecordConf(duration_s=1, segment_s=-1)


def test_cli_record_bad_url_one_line(capsys):
    from webcam3d.app.cli import main

    assert main(["record", "ftp://cam.example/live", "--duration", "1", "--out", "/nonexistent/x"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("webcam3d: error:") and "ftp" in err


# ---------------------------------------------------------------- crash safety and status
def _start_cli_record(srv: MJPEGServer, out: Path, *extra: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", "webcam3d.app.cli", "record", srv.url, "--duration", "30", "--segment", "2",
           "--timeout", "2", "--out", str(out), *extra]
    return subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _wait_for(proc: subprocess.Popen, csv_path: Path, pred, timeout: float = 60.0) -> pd.DataFrame:
    """Poll the timestamp table until pred(table) holds (the recorder still running)."""
    t_end = time.time() + timeout
    while time.time() < t_end:
        assert proc.poll() is None, proc.communicate()
        if csv_path.is_file():
            ts = read_timestamps_csv(csv_path)
            if len(ts) and pred(ts):
                return ts
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the recorder did not get that far in time")


def test_sigkill_mid_segment_loses_at_most_the_frame_in_flight(tmp_path, capsys):
    srv = MJPEGServer(fps=20).start()
    out = tmp_path / "rec"
    proc = _start_cli_record(srv, out)
    try:
        # mid-way through the second 2 s segment, after a status update of the open segment
        _wait_for(proc, out / "timestamps.csv", lambda t: t.segment.max() == 1 and (t.segment == 1).sum() >= 15)
        live = read_json(out / "recording.json")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        srv.stop()
    assert proc.returncode == -signal.SIGKILL
    assert live["status"] == "interrupted" and live["segments"][-1]["file"] == "segments/seg_00001.mjpeg"

    ts = read_timestamps_csv(out / "timestamps.csv")
    nums = decoded_numbers(out)
    decoded = [nums[s][j] if j < len(nums[s]) else None for s, j in zip(ts.segment, ts.frame)]
    ok = sum(d == n for d, n in zip(decoded, srv.sent))
    with capsys.disabled():
        print(f"\nSIGKILL mid-segment: {len(ts)} frames listed in timestamps.csv, {ok} decode from disk "
              f"(images per segment on disk: {[len(nums[s]) for s in sorted(nums)]})")
    assert len(ts) >= 20 and ok >= len(ts) - 1
    assert decoded[:-1] == srv.sent[: len(ts) - 1], "every listed frame but the last decodes, in order"

    # a valid, interrupted recording: its record, table and time model read from what is on disk
    meta, table = read_recording(out)
    assert meta["status"] == "interrupted" and meta["frames"] == len(ts) and not (out / "timestamps.parquet").exists()
    assert meta["first_wall_time"] == pytest.approx(ts.wall_time.iloc[0])
    assert list(table["index"]) == list(range(len(ts)))
    from webcam3d.app.cli import main

    capsys.readouterr()
    assert main(["offset", str(out), str(out)]) == 0
    row = capsys.readouterr().out.splitlines()[1].split("\t")
    assert row[:2] == [str(out), "0.000"] and float(row[2]) == pytest.approx(0.05, rel=0.25)
    # the cut segment is a video the workflow reads: frame count (config check, frames stage)
    seg = out / "segments" / "seg_00001.mjpeg"
    n_seg = video_info(seg)["frames"]  # complete images (a JPEG cut short is not counted)
    assert len(nums[1]) - 1 <= n_seg <= len(nums[1]) and n_seg >= (ts.segment == 1).sum() - 1
    frames, _, info = sample_video(str(seg), FramesConf(n_samples=5, min_frames=5), fps=20.0, progress=False)
    assert len(frames) == 5 and info["frames"] == n_seg


def test_recording_json_is_current_while_recording(tmp_path):
    srv = MJPEGServer(fps=20).start()
    out = tmp_path / "rec"
    metas = []
    th = threading.Thread(target=lambda: metas.append(
        read_json(record(srv.url, out, RecordConf(duration_s=3.0, segment_s=1.0, status_every_s=0.5, **FAST))
                  / "recording.json")))
    th.start()
    try:
        time.sleep(2.2)
        live = read_json(out / "recording.json")
    finally:
        th.join()
        srv.stop()
    assert live["status"] == "interrupted" and "did not finish" in live["reason"]
    assert live["frames"] >= 10 and len(live["segments"]) >= 2 and live["first_wall_time"] is not None
    assert metas[0]["status"] == "ok" and metas[0]["frames"] > live["frames"]
    assert not (out / ".recording.json.tmp").exists()


def test_sigterm_ends_an_interrupted_recording(tmp_path):
    srv = MJPEGServer(fps=20).start()
    out = tmp_path / "rec"
    proc = _start_cli_record(srv, out)
    try:
        _wait_for(proc, out / "timestamps.csv", lambda t: len(t) >= 10)
        proc.terminate()
        stdout, _ = proc.communicate(timeout=20)
    finally:
        srv.stop()
    meta = read_json(out / "recording.json")
    assert proc.returncode == 130 and "status interrupted (stopped by SIGTERM)" in stdout
    assert meta["status"] == "interrupted" and meta["reason"] == "stopped by SIGTERM" and meta["frames"] >= 10
    assert len(pd.read_parquet(out / "timestamps.parquet")) == meta["frames"]
    assert sum(len(v) for v in decoded_numbers(out).values()) == meta["frames"]


def test_credentials_never_reach_the_recording(tmp_path, monkeypatch, capsys):
    from webcam3d.app.cli import main

    srv = MJPEGServer(fps=20).start()
    host_url = srv.url.replace("http://", "")
    monkeypatch.setenv("CAM_CREDS", "viewer:Env-Secret-77")
    try:
        a = record(f"http://admin:Url-Secret-42@{host_url}", tmp_path / "a", RecordConf(duration_s=1.0, **FAST))
        assert main(["record", srv.url, "--duration", "1", "--timeout", "2", "--out", str(tmp_path / "b"),
                     "--credentials-env", "CAM_CREDS"]) == 0
    finally:
        srv.stop()
    assert read_json(a / "recording.json")["url"] == srv.url
    assert read_json(a / "recording.json")["credentials"] is True
    assert read_json(tmp_path / "b" / "recording.json")["credentials"] is True
    found = [p for p in tmp_path.rglob("*") if p.is_file() and (b"Secret" in p.read_bytes())]
    assert found == [] and "Secret" not in capsys.readouterr().out


def test_cli_record_out_is_a_file_one_line(tmp_path, capsys):
    from webcam3d.app.cli import main

    frames = [encode_number(n) for n in range(3)]
    video = tmp_path / "in.mp4"
    write_video(video, frames, fps=30, size=(frames[0].shape[1], frames[0].shape[0]))
    target = tmp_path / "taken.txt"
    target.write_text("x")
    assert main(["record", video.as_uri(), "--duration", "1", "--out", str(target)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and err.startswith("webcam3d: error:") and "not a directory" in err
    assert main(["record", video.as_uri(), "--duration", "1", "--out", str(target / "rec")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "cannot create the recording directory" in err
    assert target.read_text() == "x"


def test_read_timestamps_csv_drops_a_cut_line(tmp_path):
    p = tmp_path / "timestamps.csv"
    p.write_text("index,segment,frame,wall_time,connection\r\n0,0,0,1.500000,0\r\n1,0,1,1.55")
    ts = read_timestamps_csv(p)
    assert list(ts["index"]) == [0] and ts.wall_time.dtype == np.float64
    assert len(read_timestamps_csv(tmp_path / "missing.csv")) == 0
