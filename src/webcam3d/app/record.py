"""Record a live stream (or a video file) into MJPEG segments with per-frame wall-clock times.

Layout of a recording directory `out/`:
    segments/seg_00000.mjpeg, ...   MJPEG streams (one JPEG image per frame, concatenated);
                                    OpenCV and FFmpeg read them as videos
    timestamps.csv                  one row per frame, written and flushed after its frame
    timestamps.parquet              the same table (RECORDING schema), at the end
    recording.json                  url (credentials removed), whether it had credentials, start,
                                    fps estimate, segments, reconnects, events, status and reason

Nothing already received is lost when the recorder is killed (kill -9, power to the process
cut): each frame is appended to its segment and flushed before its timestamp row is, and a cut
MJPEG stream decodes up to its last complete image (a container indexed at the end, as mp4,
is unreadable when cut). recording.json is replaced atomically at the start, at every new
segment or event and every `status_every_s` seconds with status "interrupted", and at the end
with the final status: "ok", "interrupted" (stopped by Ctrl-C or SIGTERM; frames kept) or
"failed" (no frame received). A killed recording therefore reads as "interrupted", and
`read_recording` takes its table from timestamps.csv.

A new segment starts every `segment_s` seconds, after every reconnect and when the frame size
changes. `wall_time` is the time (Unix seconds, this machine's clock) at which the frame was
*received*; network and encoder latency make it later than the capture time by a roughly
constant amount per camera. MJPEG holds no frame rate (FFmpeg reads it as 25 fps): the true
times are in the timestamp table and `fps_estimate` in recording.json.

Two recordings started together on the same machine share that clock, so
`initial_offset(a, b)` = first wall time of b - first wall time of a is an initial estimate
of the time offset beta_b (camera a as reference), good to about the latency difference of
the two streams (typically 0.1-2 s); synchronisation refines it. `time_model(rec)` returns
(alpha, beta) of frame j -> t = alpha * j + beta on the wall clock.

Only http(s), rtsp and file URLs are accepted (webcam3d.app.stream_url); the URL goes to
cv2.VideoCapture as one string argument, never through a shell.
"""

from __future__ import annotations

import csv
import logging
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from io import StringIO
from pathlib import Path
from urllib.parse import urlsplit

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from webcam3d.app.stream_url import entry_url, has_credentials, redact_url, validate_url
from webcam3d.io import InputError, read_json, read_table, write_json, write_table
from webcam3d.schemas import RECORDING

log = logging.getLogger(__name__)

COLUMNS = ["index", "segment", "frame", "wall_time", "connection"]
IN_PROGRESS = "recording did not finish: still running, or stopped before the end (killed)"


@dataclass(frozen=True, kw_only=True)
class RecordConf:
    """Recorder options.

    duration_s: total wall-clock time to record (s). segment_s: length of one segment (s).
    fps: nominal frame rate (None: from the stream, else 25); it paces file:// input and is
    stored in recording.json, the true times are in the timestamp table.
    reconnect_wait_s: pause before reconnecting. open_timeout_s / read_timeout_s: FFmpeg
    timeouts so a dead stream cannot hang the loop. jpeg_quality: 1-100, of the stored frames.
    status_every_s: how often recording.json is brought up to date while recording.
    realtime_files: pace file:// input at its frame rate, like a live stream.
    """

    duration_s: float
    segment_s: float = 300.0
    fps: float | None = None
    reconnect_wait_s: float = 1.0
    open_timeout_s: float = 5.0
    read_timeout_s: float = 5.0
    jpeg_quality: int = 90
    status_every_s: float = 5.0
    realtime_files: bool = True

    def __post_init__(self) -> None:
        if not self.duration_s > 0:
            raise ValueError(f"duration must be > 0 s, got {self.duration_s}")
        if not self.segment_s > 0:
            raise ValueError(f"segment length must be > 0 s, got {self.segment_s}")
        if not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"JPEG quality must be in 1..100, got {self.jpeg_quality}")


def _open(source: str, conf: RecordConf) -> cv2.VideoCapture:
    params = [
        cv2.CAP_PROP_OPEN_TIMEOUT_MSEC,
        int(conf.open_timeout_s * 1000),
        cv2.CAP_PROP_READ_TIMEOUT_MSEC,
        int(conf.read_timeout_s * 1000),
    ]
    return cv2.VideoCapture(source, cv2.CAP_FFMPEG, params)


class _Segments:
    """The MJPEG segments of one recording. write() JPEG-encodes a frame, appends it to the open
    segment and flushes it to the operating system before it returns."""

    def __init__(self, seg_dir: Path, jpeg_quality: int):
        self.seg_dir = seg_dir
        self.params = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
        self.fh = None
        self.index = -1
        self.frames_in_segment = 0
        self.started = 0.0
        self.files: list[dict] = []
        self.size: tuple[int, int] = (0, 0)

    def new(self, size: tuple[int, int], now: float) -> None:
        self.close()
        self.index += 1
        path = self.seg_dir / f"seg_{self.index:05d}.mjpeg"
        self.fh = path.open("xb")
        self.frames_in_segment = 0
        self.started = now
        self.size = size
        self.files.append({"segment": self.index, "file": f"segments/{path.name}", "frames": 0})

    def write(self, img: np.ndarray) -> int:
        assert self.fh is not None
        ok, jpg = cv2.imencode(".jpg", img, self.params)
        if not ok:
            raise OSError(f"{self.files[-1]['file']}: cannot encode a frame as JPEG")
        self.fh.write(jpg.tobytes())
        self.fh.flush()
        self.frames_in_segment += 1
        self.files[-1]["frames"] = self.frames_in_segment
        return self.frames_in_segment - 1

    def close(self) -> None:
        if self.fh is not None:
            self.fh.close()
            self.fh = None


class _Stopped(Exception):
    """SIGTERM arrived while recording."""


@contextmanager
def _sigterm_stops() -> Iterator[None]:
    """Turn SIGTERM into _Stopped while recording (main thread only: signal handlers can be
    set nowhere else), so that `kill PID` ends the recording with its final record."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise _Stopped()

    previous = signal.signal(signal.SIGTERM, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _write_status(meta: dict, path: Path) -> None:
    """Replace recording.json atomically (a reader sees the old or the new record, never half)."""
    tmp = path.with_name(f".{path.name}.tmp")
    write_json(meta, tmp)
    os.replace(tmp, path)


def read_timestamps_csv(path: Path) -> pd.DataFrame:
    """The timestamp table as written frame by frame; a last line cut short is dropped."""
    text = path.read_text() if path.is_file() else ""
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    df = pd.read_csv(StringIO(text or ",".join(COLUMNS) + "\n"))
    return df.astype({"index": "int64", "segment": "int64", "frame": "int64", "wall_time": "float64"})


def _new_recording_dir(out: Path) -> Path:
    """Create out/segments/; refuse a directory that holds a recording, or a path that is a file."""
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a directory; give a new directory for the recording")
    if (out / "recording.json").exists() or (out / "timestamps.csv").exists():
        raise FileExistsError(f"{out}: already holds a recording; choose a new directory")
    seg_dir = out / "segments"
    try:
        seg_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{out}: cannot create the recording directory ({exc.strerror})") from None
    return seg_dir


class _Recorder:
    """One recording in progress: its segments, timestamp table, counters, events and status."""

    def __init__(self, url: str, out: Path, seg_dir: Path, conf: RecordConf, clock: Callable[[], float]):
        self.url, self.out, self.conf, self.clock = url, out, conf, clock
        self.shown = redact_url(url)
        self.segs = _Segments(seg_dir, conf.jpeg_quality)
        self.start = clock()
        self.deadline = self.start + conf.duration_s
        self.connections = self.reconnects = self.n = 0
        self.failures: list[str] = []
        self.wall: list[float] = []
        self.fps: float | None = None
        self.stopped = ""
        self.status_at = self.start
        self.fh = (out / "timestamps.csv").open("x", newline="")
        self.table = csv.writer(self.fh)
        self.table.writerow(COLUMNS)
        self.fh.flush()
        self.bar = tqdm(total=round(conf.duration_s), unit="s", desc=f"recording {self.shown}", disable=None)
        self.write_status()

    def event(self, text: str) -> None:
        self.failures.append(f"{self.clock() - self.start:.1f}s: {text}")
        self.write_status()

    def add_frame(self, img: np.ndarray, now: float, new_connection: bool) -> None:
        """Append a frame (a new segment first when due), then its timestamp row."""
        h, w = img.shape[:2]
        new_segment = new_connection or now - self.segs.started >= self.conf.segment_s or (w, h) != self.segs.size
        if new_segment:
            self.segs.new((w, h), now)
        j = self.segs.write(img)
        self.table.writerow([self.n, self.segs.index, j, f"{now:.6f}", self.connections - 1])
        self.fh.flush()
        self.n += 1
        self.wall.append(float(f"{now:.6f}"))
        self.bar.update(max(0, min(round(now - self.start), self.bar.total) - self.bar.n))
        self.bar.set_postfix(frames=self.n, reconnects=self.reconnects, refresh=False)
        if new_segment or self.n == 1 or now - self.status_at >= self.conf.status_every_s:
            self.write_status()

    def meta(self, status: str, reason: str, wall: np.ndarray) -> dict:
        dt = np.diff(wall) if len(wall) > 1 else np.array([])
        return {
            "url": self.shown,
            "credentials": has_credentials(self.url),
            "status": status,
            "reason": reason,
            "started": self.start,
            "updated": self.clock(),
            "duration_s": self.conf.duration_s,
            "segment_s": self.conf.segment_s,
            "frames": len(wall),
            "first_wall_time": float(wall[0]) if len(wall) else None,
            "fps_estimate": float(1.0 / np.median(dt)) if len(dt) and np.median(dt) > 0 else None,
            "nominal_fps": self.fps,
            "connections": self.connections,
            "reconnects": self.reconnects,
            "events": self.failures,
            "segments": self.segs.files,
        }

    def write_status(self) -> None:
        """recording.json as of now, with status "interrupted" until finish() replaces it."""
        self.status_at = self.clock()
        _write_status(self.meta("interrupted", IN_PROGRESS, np.asarray(self.wall)), self.out / "recording.json")

    def close(self) -> None:
        self.segs.close()
        self.bar.close()
        self.fh.close()

    def finish(self) -> Path:
        """Write timestamps.parquet and the final recording.json; returns the directory."""
        self.close()
        df = read_timestamps_csv(self.out / "timestamps.csv")
        write_table(df, self.out / "timestamps.parquet", RECORDING)
        if not self.n:
            status = "failed"
            reason = ("no frame received: " + "; ".join(self.failures[-3:])) if self.failures else "no frame received"
        else:
            status, reason = ("interrupted", self.stopped) if self.stopped else ("ok", "")
        _write_status(self.meta(status, reason, df.wall_time.to_numpy()), self.out / "recording.json")
        log.info("recorded %d frames in %d segments (%d reconnects) to %s", self.n, len(self.segs.files),
                 self.reconnects, self.out)
        return self.out


def _connect(rec: _Recorder, source: str) -> cv2.VideoCapture | None:
    """Open the stream; None (event recorded) when it cannot be opened."""
    cap = _open(source, rec.conf)
    if not cap.isOpened():
        cap.release()
        log.warning("cannot open %s; retrying in %.1f s", rec.shown, rec.conf.reconnect_wait_s)
        rec.event("cannot open stream")
        return None
    if rec.connections:
        rec.reconnects += 1
        log.info("reconnected to %s (reconnect %d)", rec.shown, rec.reconnects)
    rec.connections += 1
    stream_fps = cap.get(cv2.CAP_PROP_FPS)
    rec.fps = rec.conf.fps or (stream_fps if 1.0 <= stream_fps <= 240.0 else 25.0)
    return cap


def _read_connection(rec: _Recorder, cap: cv2.VideoCapture, is_file: bool) -> str:
    """Record frames from an open capture until the deadline or the end of the stream; returns
    why it ended."""
    clock, first_frame, t_open = rec.clock, True, rec.clock()
    while True:
        if clock() >= rec.deadline:
            return "duration reached"
        ok, img = cap.read()
        now = clock()
        if not ok or img is None:
            return "end of file" if is_file else "stream dropped"
        rec.add_frame(img, now, first_frame)
        first_frame = False
        if is_file and rec.conf.realtime_files:
            t_next = t_open + rec.n / rec.fps
            time.sleep(max(0.0, min(t_next - clock(), rec.deadline - clock())))


def _record_until_deadline(rec: _Recorder, source: str, is_file: bool) -> None:
    """Connect, record, reconnect after every drop until the duration is over (a file: once)."""
    clock, wait = rec.clock, rec.conf.reconnect_wait_s
    while clock() < rec.deadline:
        cap = _connect(rec, source)
        if cap is None:
            if is_file:
                break
            time.sleep(max(0.0, min(wait, rec.deadline - clock())))
            continue
        try:
            ended = _read_connection(rec, cap, is_file)
        finally:
            rec.segs.close()
            cap.release()
        if ended != "duration reached":
            log.warning("%s after %d frames: %s", rec.shown, rec.n, ended)
            rec.event(ended)
        if is_file:
            break
        if clock() < rec.deadline:
            time.sleep(max(0.0, min(wait, rec.deadline - clock())))


def record(
    url: str,
    out_dir: str | Path,
    conf: RecordConf,
    clock: Callable[[], float] = time.time,
) -> Path:
    """Record `url` for conf.duration_s seconds into `out_dir` (layout in the module docstring).

    Returns the recording directory. Never raises on stream drops: it reconnects until the
    duration is over, and records status "ok" (frames received), "interrupted" (stopped by
    Ctrl-C or SIGTERM) or "failed" with the reason. Raises InputError for a bad URL or output
    path and FileExistsError if out_dir already holds a recording.
    """
    source = validate_url(url)
    is_file = urlsplit(url).scheme.lower() == "file"
    out = Path(out_dir)
    seg_dir = _new_recording_dir(out)
    rec = _Recorder(url, out, seg_dir, conf, clock)
    try:
        with _sigterm_stops():
            _record_until_deadline(rec, source, is_file)
    except KeyboardInterrupt:
        rec.stopped = "interrupted by the user"
    except _Stopped:
        rec.stopped = "stopped by SIGTERM"
    finally:
        rec.close()
    if rec.stopped:
        rec.failures.append(f"{clock() - rec.start:.1f}s: {rec.stopped}")
        log.warning("%s; closing the recording", rec.stopped)
    return rec.finish()


def record_entry(name: str, entry: Mapping, out_dir: str | Path, environ: Mapping[str, str]) -> dict:
    """Record one `recordings:` entry of the workflow configuration (url, duration, segment,
    fps, reconnect_wait, credentials_env or credentials_file) into out_dir; returns its
    recording.json record. InputError naming the recording when it is not "ok"."""
    conf = RecordConf(
        duration_s=entry["duration"],
        segment_s=entry.get("segment", 300.0),
        fps=entry.get("fps"),
        reconnect_wait_s=entry.get("reconnect_wait", 1.0),
    )
    try:
        out = record(entry_url(entry, environ), out_dir, conf)
    except InputError as exc:
        raise InputError(f"recording {name}: {exc}") from None
    meta = read_json(out / "recording.json")
    if meta["status"] != "ok":
        raise InputError(f"recording {name} {meta['status']} ({meta['frames']} frames): {meta['reason']}")
    return meta


def read_recording(rec_dir: str | Path) -> tuple[dict, pd.DataFrame]:
    """(recording.json record, timestamp table) of a recording directory. The table of a
    recording that did not finish comes from timestamps.csv, and its record's frames and
    first_wall_time from that table."""
    rec_dir = Path(rec_dir)
    if not (rec_dir / "recording.json").is_file():
        raise InputError(f"{rec_dir}: not a recording directory (no recording.json)")
    meta = read_json(rec_dir / "recording.json")
    if (rec_dir / "timestamps.parquet").is_file():
        df = read_table(rec_dir / "timestamps.parquet", RECORDING)
    else:
        df = RECORDING.validate(read_timestamps_csv(rec_dir / "timestamps.csv"), str(rec_dir / "timestamps.csv"))
    if meta.get("status") == "interrupted":
        meta = meta | {"frames": len(df), "first_wall_time": float(df.wall_time.iloc[0]) if len(df) else None}
    return meta, df


def time_model(rec_dir: str | Path) -> tuple[float, float]:
    """(alpha, beta): least-squares fit wall_time ~ alpha * index + beta over all frames."""
    _, df = read_recording(rec_dir)
    if len(df) < 2:
        raise InputError(f"{rec_dir}: fewer than 2 frames recorded")
    alpha, beta = np.polyfit(df["index"].to_numpy(float), df.wall_time.to_numpy(), 1)
    return float(alpha), float(beta)


def initial_offset(ref_dir: str | Path, other_dir: str | Path) -> float:
    """Initial time offset (s) of recording `other` relative to `ref`: first-frame wall time
    of other minus that of ref. Valid when both were recorded on the same machine (one clock)."""
    a, _ = read_recording(ref_dir)
    b, _ = read_recording(other_dir)
    if a["first_wall_time"] is None or b["first_wall_time"] is None:
        raise InputError(f"{ref_dir} or {other_dir}: recording has no frames")
    return float(b["first_wall_time"] - a["first_wall_time"])
