"""Record a live stream (or a video file) into mp4 segments with per-frame wall-clock times.

Layout of a recording directory `out/`:
    segments/seg_00000.mp4, seg_00001.mp4, ...   mp4v segments, each closed cleanly
    timestamps.csv                                written and flushed frame by frame
    timestamps.parquet                            the same table (RECORDING schema), at the end
    recording.json                                url (credentials removed), start, fps estimate,
                                                  segments, reconnects, status and reason

A new segment starts every `segment_s` seconds and after every reconnect, so a dropped
connection never damages what was already written. `wall_time` is the time (Unix seconds,
this machine's clock) at which the frame was *received*; network and encoder latency make it
later than the capture time by a roughly constant amount per camera.

Two recordings started together on the same machine share that clock, so
`initial_offset(a, b)` = first wall time of b - first wall time of a is an initial estimate
of the time offset beta_b (camera a as reference), good to about the latency difference of
the two streams (typically 0.1-2 s); synchronisation refines it. `time_model(rec)` returns
(alpha, beta) of frame j -> t = alpha * j + beta on the wall clock.

Only http(s), rtsp and file URLs are accepted; the URL goes to cv2.VideoCapture as one string
argument, never through a shell.
"""

from __future__ import annotations

import csv
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import unquote, urlsplit, urlunsplit

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from webcam3d.io import InputError, read_json, read_table, write_json, write_table
from webcam3d.schemas import RECORDING

log = logging.getLogger(__name__)

ALLOWED_SCHEMES = ("http", "https", "rtsp", "file")


@dataclass(frozen=True, kw_only=True)
class RecordConf:
    """Recorder options.

    duration_s: total wall-clock time to record (s). segment_s: length of one mp4 segment (s).
    fps: nominal frame rate written into the mp4 container (None: from the stream, else 25);
    the true times are in the timestamp table. reconnect_wait_s: pause before reconnecting.
    open_timeout_s / read_timeout_s: FFmpeg timeouts so a dead stream cannot hang the loop.
    realtime_files: pace file:// input at its frame rate, like a live stream.
    """

    duration_s: float
    segment_s: float = 300.0
    fps: float | None = None
    reconnect_wait_s: float = 1.0
    open_timeout_s: float = 5.0
    read_timeout_s: float = 5.0
    fourcc: str = "mp4v"
    realtime_files: bool = True

    def __post_init__(self) -> None:
        if not self.duration_s > 0:
            raise ValueError(f"duration must be > 0 s, got {self.duration_s}")
        if not self.segment_s > 0:
            raise ValueError(f"segment length must be > 0 s, got {self.segment_s}")


def validate_url(url: str) -> str:
    """Check a stream URL and return the string to give cv2.VideoCapture.

    Accepts http://, https://, rtsp:// (with a host) and file:// (an existing local file,
    returned as a plain path). Raises InputError with the reason otherwise.
    """
    if not isinstance(url, str) or not url.strip():
        raise InputError("stream URL is empty")
    if any(ord(c) < 32 or c in " \x7f" for c in url):
        raise InputError(f"{url!r}: URL contains whitespace or control characters")
    parts = urlsplit(url)
    scheme = parts.scheme.lower()
    if scheme not in ALLOWED_SCHEMES:
        hint = " (for a local file write file:///absolute/path)" if not scheme or len(scheme) == 1 else ""
        raise InputError(
            f"{redact_url(url)}: unsupported URL scheme {parts.scheme or '(none)'!r}; "
            f"use one of {', '.join(s + '://' for s in ALLOWED_SCHEMES)}{hint}"
        )
    if scheme == "file":
        if parts.netloc not in ("", "localhost"):
            raise InputError(f"{url}: file URLs must be local (file:///path)")
        path = Path(unquote(parts.path))
        if not path.is_file():
            raise InputError(f"{path}: video file does not exist")
        return str(path)
    if not parts.hostname:
        raise InputError(f"{redact_url(url)}: URL has no host")
    return url


def redact_url(url: str) -> str:
    """The URL without user:password, for logs and metadata."""
    parts = urlsplit(url)
    if parts.username is None and parts.password is None:
        return url
    host = parts.hostname or ""
    if parts.port:
        host += f":{parts.port}"
    return urlunsplit((parts.scheme, host, parts.path, parts.query, parts.fragment))


def _open(source: str, conf: RecordConf) -> cv2.VideoCapture:
    params = [
        cv2.CAP_PROP_OPEN_TIMEOUT_MSEC,
        int(conf.open_timeout_s * 1000),
        cv2.CAP_PROP_READ_TIMEOUT_MSEC,
        int(conf.read_timeout_s * 1000),
    ]
    return cv2.VideoCapture(source, cv2.CAP_FFMPEG, params)


class _Segments:
    """Opens, fills and cleanly closes the mp4 segments of one recording."""

    def __init__(self, seg_dir: Path, fourcc: str):
        self.seg_dir = seg_dir
        self.fourcc = fourcc
        self.writer: cv2.VideoWriter | None = None
        self.index = -1
        self.frames_in_segment = 0
        self.started = 0.0
        self.files: list[dict] = []
        self.size: tuple[int, int] = (0, 0)

    def new(self, size: tuple[int, int], fps: float, now: float) -> None:
        self.close()
        self.index += 1
        path = self.seg_dir / f"seg_{self.index:05d}.mp4"
        self.writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*self.fourcc), fps, size)
        if not self.writer.isOpened():
            raise OSError(f"{path}: cannot open video writer ({self.fourcc})")
        self.frames_in_segment = 0
        self.started = now
        self.size = size
        self.files.append({"segment": self.index, "file": f"segments/{path.name}", "frames": 0})

    def write(self, img: np.ndarray) -> int:
        assert self.writer is not None
        self.writer.write(img)
        self.frames_in_segment += 1
        self.files[-1]["frames"] = self.frames_in_segment
        return self.frames_in_segment - 1

    def close(self) -> None:
        if self.writer is not None:
            self.writer.release()
            self.writer = None


def record(
    url: str,
    out_dir: str | Path,
    conf: RecordConf,
    clock: Callable[[], float] = time.time,
) -> Path:
    """Record `url` for conf.duration_s seconds into `out_dir` (layout in the module docstring).

    Returns the recording directory. Never raises on stream drops: it reconnects until the
    duration is over, and records status "ok" (frames received), or "failed" with the reason.
    Raises InputError for a bad URL and FileExistsError if out_dir already holds a recording.
    """
    source = validate_url(url)
    is_file = urlsplit(url).scheme.lower() == "file"
    out = Path(out_dir)
    if (out / "recording.json").exists() or (out / "timestamps.csv").exists():
        raise FileExistsError(f"{out}: already holds a recording; choose a new directory")
    seg_dir = out / "segments"
    seg_dir.mkdir(parents=True, exist_ok=True)

    segs = _Segments(seg_dir, conf.fourcc)
    start = clock()
    deadline = start + conf.duration_s
    connections = 0
    reconnects = 0
    failures: list[str] = []
    n = 0
    csv_path = out / "timestamps.csv"
    bar = tqdm(total=round(conf.duration_s), unit="s", desc=f"recording {redact_url(url)}", disable=None)
    with csv_path.open("w", newline="") as fh:
        table = csv.writer(fh)
        table.writerow(["index", "segment", "frame", "wall_time", "connection"])
        try:
            while clock() < deadline:
                cap = _open(source, conf)
                if not cap.isOpened():
                    cap.release()
                    failures.append(f"{clock() - start:.1f}s: cannot open stream")
                    log.warning("cannot open %s; retrying in %.1f s", redact_url(url), conf.reconnect_wait_s)
                    if is_file:
                        break
                    time.sleep(max(0.0, min(conf.reconnect_wait_s, deadline - clock())))
                    continue
                if connections:
                    reconnects += 1
                    log.info("reconnected to %s (reconnect %d)", redact_url(url), reconnects)
                connections += 1
                stream_fps = cap.get(cv2.CAP_PROP_FPS)
                fps = conf.fps or (stream_fps if 1.0 <= stream_fps <= 240.0 else 25.0)
                first_frame = True
                t_open = clock()
                ended = "duration reached"
                try:
                    while True:
                        now = clock()
                        if now >= deadline:
                            break
                        ok, img = cap.read()
                        now = clock()
                        if not ok or img is None:
                            ended = "end of file" if is_file else "stream dropped"
                            break
                        h, w = img.shape[:2]
                        if first_frame or now - segs.started >= conf.segment_s or (w, h) != segs.size:
                            segs.new((w, h), fps, now)
                            first_frame = False
                        j = segs.write(img)
                        table.writerow([n, segs.index, j, f"{now:.6f}", connections - 1])
                        fh.flush()
                        n += 1
                        bar.update(max(0, min(round(now - start), bar.total) - bar.n))
                        bar.set_postfix(frames=n, reconnects=reconnects, refresh=False)
                        if is_file and conf.realtime_files:
                            t_next = t_open + n / fps
                            time.sleep(max(0.0, min(t_next - clock(), deadline - clock())))
                finally:
                    segs.close()
                    cap.release()
                if ended != "duration reached":
                    failures.append(f"{clock() - start:.1f}s: {ended}")
                    log.warning("%s after %d frames: %s", redact_url(url), n, ended)
                if is_file:
                    break
                if clock() < deadline:
                    time.sleep(max(0.0, min(conf.reconnect_wait_s, deadline - clock())))
        except KeyboardInterrupt:
            failures.append(f"{clock() - start:.1f}s: interrupted by the user")
            log.warning("interrupted; closing the recording")
    segs.close()
    bar.close()

    df = pd.read_csv(csv_path)
    df = df.astype({"index": "int64", "segment": "int64", "frame": "int64", "wall_time": "float64"})
    write_table(df, out / "timestamps.parquet", RECORDING)
    dt = np.diff(df.wall_time.to_numpy()) if len(df) > 1 else np.array([])
    meta = {
        "url": redact_url(url),
        "status": "ok" if n else "failed",
        "reason": "" if n else ("no frame received: " + "; ".join(failures[-3:]) if failures else "no frame received"),
        "started": start,
        "duration_s": conf.duration_s,
        "segment_s": conf.segment_s,
        "frames": n,
        "first_wall_time": float(df.wall_time.iloc[0]) if n else None,
        "fps_estimate": float(1.0 / np.median(dt)) if len(dt) and np.median(dt) > 0 else None,
        "connections": connections,
        "reconnects": reconnects,
        "events": failures,
        "segments": segs.files,
    }
    write_json(meta, out / "recording.json")
    log.info("recorded %d frames in %d segments (%d reconnects) to %s", n, len(segs.files), reconnects, out)
    return out


def read_recording(rec_dir: str | Path) -> tuple[dict, pd.DataFrame]:
    """(recording.json record, timestamp table) of a recording directory."""
    rec_dir = Path(rec_dir)
    if not (rec_dir / "recording.json").is_file():
        raise InputError(f"{rec_dir}: not a recording directory (no recording.json)")
    return read_json(rec_dir / "recording.json"), read_table(rec_dir / "timestamps.parquet", RECORDING)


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
