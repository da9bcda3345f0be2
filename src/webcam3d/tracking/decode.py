"""Reading the video: frames in order (read_frames), the decoder's luma plane (luma_mapping),
the decode-only timing probe (DecodeProbe), and worker threads that run decoding and
segmentation ahead of the tracking (Stage, Paused)."""

from __future__ import annotations

import itertools
import queue
import threading
import time
from pathlib import Path

import cv2
import numpy as np


class DecodeProbe:
    """Decode-only timing of the same video on a second capture (plain BGR decoding, as
    any OpenCV user reads it), run in chunks interleaved with the tracking so that both
    see the same machine load; at most `budget` frames."""

    def __init__(self, video: Path, budget: int):
        self.cap = cv2.VideoCapture(str(video)) if budget > 0 else None
        self.threads = int(self.cap.get(cv2.CAP_PROP_N_THREADS)) if self.cap is not None else 0
        """FFmpeg decoding threads of the probe's capture (its default: one per core)."""
        self.left = budget
        self.frames, self.seconds, self.cpu, self.thread_cpu = 0, 0.0, 0.0, 0.0

    def run(self, n: int) -> None:
        if self.cap is None or self.left <= 0:
            return
        t, c, m = time.perf_counter(), time.process_time(), time.thread_time()
        k = 0
        for k in range(1, min(n, self.left) + 1):
            if not self.cap.read()[0]:
                self.left = 0
                k -= 1
                break
        self.seconds += time.perf_counter() - t
        self.cpu += time.process_time() - c
        self.thread_cpu += time.thread_time() - m  # of the calling thread only
        self.frames += k
        self.left -= k

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("nan")

    def close(self) -> None:
        if self.cap is not None:
            self.cap.release()


def luma_mapping(video: Path) -> tuple[float, float] | None:
    """(a, b) with BGR-converted grey = a * y + b for the decoder's raw single-channel output y
    (the luma plane of planar YUV with FFmpeg), fitted on the first frame; None when raw
    output is not a usable luma plane (then frames are decoded to BGR)."""
    raw, bgr = cv2.VideoCapture(str(video)), cv2.VideoCapture(str(video))
    try:
        raw.set(cv2.CAP_PROP_CONVERT_RGB, 0)
        ok1, y = raw.read()
        ok2, x = bgr.read()
    finally:
        raw.release()
        bgr.release()
    if not (ok1 and ok2) or y is None or y.ndim != 2 or y.dtype != np.uint8 or y.shape != x.shape[:2]:
        return None
    g = cv2.cvtColor(x, cv2.COLOR_BGR2GRAY)[::2, ::2].ravel().astype(float)
    yy = y[::2, ::2].ravel().astype(float)
    if yy.std() < 2 or g.std() < 2:
        return (1.0, 0.0) if np.abs(g - yy).mean() < 3 else None
    if np.corrcoef(g, yy)[0, 1] < 0.98:
        return None
    a, b = np.polyfit(yy, g, 1)
    return (float(a), float(b)) if 0.8 < a < 1.4 else None


def read_frames(video: Path, gray: bool, decode_threads: int = 0, every: int = 1):
    """Yield decoded frames in order (grey if `gray`, else BGR); decode_threads > 0 sets
    FFmpeg's decoding threads (0 = its default). With every > 1 only every every-th frame is
    retrieved; the others are decoded (grabbed) and yielded as None. Decoding ahead in a
    worker thread: Stage(read_frames(...))."""
    params = [cv2.CAP_PROP_N_THREADS, decode_threads] if decode_threads > 0 else []
    cap = cv2.VideoCapture(str(video), cv2.CAP_FFMPEG, params) if params else cv2.VideoCapture(str(video))
    if params and not cap.isOpened():  # another backend
        cap = cv2.VideoCapture(str(video))
    if gray:
        cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
    try:
        for j in itertools.count():
            if j % every:
                if not cap.grab():
                    return
                yield None
                continue
            ok, img = cap.read()
            if not ok:
                return
            yield img
    finally:
        cap.release()


class Stage:
    """Iterator over `src` run ahead in a worker thread, at most `depth` items ahead:
    yields fn(item) for each item of `src` in order (the item itself when fn is None; then
    the worker's work is fetching it from src, e.g. decoding). Exceptions raised in the
    worker are raised in the consumer. `lock` is held while the worker works on an item:
    `with stage.lock:` pauses it (the decode-only probe is timed while no stage runs).
    close() stops the worker and waits for it (it also closes nothing else: the consumer
    owns `src`)."""

    _END = object()

    def __init__(self, src, fn=None, depth: int = 4, name: str = "stage"):
        self.src, self.fn = iter(src), fn
        self.q: queue.Queue = queue.Queue(maxsize=depth)
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.cpu = 0.0  # the worker's CPU seconds, once it has ended
        self.thread = threading.Thread(target=self._work, name=name, daemon=True)
        self.thread.start()

    def _put(self, x) -> None:
        while not self.stop.is_set():
            try:
                self.q.put(x, timeout=0.05)
                return
            except queue.Full:
                pass

    def _work(self) -> None:
        c0 = time.thread_time()
        try:
            self._loop()
        finally:
            self.cpu = time.thread_time() - c0

    def _loop(self) -> None:
        try:
            while not self.stop.is_set():
                if self.fn is None:
                    with self.lock:
                        item = next(self.src, self._END)
                    out = item
                else:
                    item = next(self.src, self._END)
                    if item is self._END:
                        out = item
                    else:
                        with self.lock:
                            out = self.fn(item)
                if item is self._END:
                    break
                self._put((True, out))
        except BaseException as exc:  # handed to the consumer
            self._put((False, exc))
        self._put((True, self._END))

    def __iter__(self):
        return self

    def __next__(self):
        while True:
            try:
                ok, out = self.q.get(timeout=0.05)
                break
            except queue.Empty:
                if self.stop.is_set() or not self.thread.is_alive() and self.q.empty():
                    raise StopIteration from None
        if not ok:
            self.close()
            raise out
        if out is self._END:
            self.close()
            raise StopIteration
        return out

    def close(self) -> None:
        self.stop.set()
        while self.thread.is_alive():
            try:
                self.q.get(timeout=0.05)
            except queue.Empty:
                pass


class Paused:
    """Context manager: holds the locks of `stages` (downstream first), i.e. no worker is
    working while inside."""

    def __init__(self, stages: list[Stage]):
        self.stages = stages

    def __enter__(self):
        for st in reversed(self.stages):
            st.lock.acquire()

    def __exit__(self, *exc):
        for st in self.stages:
            st.lock.release()
