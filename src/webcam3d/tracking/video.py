"""Tracking one video (track_video) and the rule entry (main)."""

from __future__ import annotations

import itertools
import logging
import time
from dataclasses import asdict, replace
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from webcam3d import io
from webcam3d.schemas import TRACKS
from webcam3d.tracking.association import MultiTracker
from webcam3d.tracking.conf import TrackerConf, make_conf
from webcam3d.tracking.csrt import CsrtTracks
from webcam3d.tracking.decode import DecodeProbe, Paused, Stage, luma_mapping, read_frames
from webcam3d.tracking.detection import Detector, reported
from webcam3d.tracking.postprocess import post_process
from webcam3d.tracking.tables import empty_tracks

log = logging.getLogger(__name__)


def _failed(reason: str, **info) -> tuple[pd.DataFrame, dict]:
    log.warning("tracking failed: %s", reason)
    return empty_tracks(), {"status": "failed", "reason": reason, "n_tracks": 0} | info


def _head_frames(frames, n_warm: int, frame_bytes: int, max_bytes: float = 256e6) -> list:
    """The first 3 * n_warm frames of the iterator `frames` (fewer when they would need more
    than max_bytes; fewer when the video is shorter)."""
    n = min(3 * n_warm, max(n_warm, int(max_bytes // max(frame_bytes, 1))))
    return list(itertools.islice(frames, n))


def _warm_grays(head: list, n_warm: int, lut: np.ndarray | None, gray: bool) -> list[np.ndarray]:
    """Full-range grey copies of `n_warm` frames spread over `head` (decoder luma mapped
    through `lut` when given; BGR frames converted)."""
    if not head or n_warm <= 0:
        return []
    have = [k for k, f in enumerate(head) if f is not None]
    if not have:
        return []
    keep = [have[k] for k in np.unique(np.linspace(0, len(have) - 1, min(n_warm, len(have))).round().astype(int))]
    if not gray:
        return [cv2.cvtColor(head[k], cv2.COLOR_BGR2GRAY) for k in keep]
    return [head[k] if lut is None else cv2.LUT(head[k], lut) for k in keep]


def track_video(
    video: str | Path,
    conf: TrackerConf | dict | str | None = None,
    progress: bool = True,
    fps: float | None = None,
    max_threads: int | None = None,
    background: np.ndarray | None = None,
) -> tuple[pd.DataFrame, dict]:
    """Track moving objects in one video (fps: overrides the container's frame rate, used
    for the duration filter; max_threads: caps conf.threads, e.g. at the rule's cores;
    background: the whole video's background, BGR or full-range grey [H x W], used when
    conf.background is "video" (else sampled here, webcam3d.frames.sample_video)).

    Returns (tracks, info): tracks in schemas.TRACKS (empty on failure), info with status
    ("ok"/"failed"), reason, frames_processed, seconds, fps (frames/s achieved, decode
    included), decode_fps (decode-only frame rate measured in the same run, interleaved),
    fps_ratio, cpu_ratio (the same with process CPU time), n_tracks, video fps/width/height,
    filter counts, and background (the tracker's full-res grey background, uint8, for
    drawing; not JSON: main() drops it). Never raises on bad input: an unopenable video, too
    few frames or no motion give an empty table with status "failed" and the reason.
    """
    conf = make_conf(conf)
    video = Path(video)
    base = {"video": str(video), "method": conf.method, "frames_processed": 0}
    try:
        vi = io.video_info(video)
    except io.InputError as exc:
        return _failed(str(exc), **base)
    fps = fps or (vi["fps"] if vi["fps"] and vi["fps"] > 0 else 25.0)
    base |= {"video_fps": fps, "width": vi["width"], "height": vi["height"]}
    if 0 < vi["frames"] < conf.min_frames:
        return _failed(f"{video}: only {vi['frames']} frames; tracking needs at least {conf.min_frames}", **base)
    bg = None
    if conf.background == "video" and conf.method != "csrt":
        try:
            bg = _video_background(video, vi, background, progress)
        except io.InputError as exc:
            return _failed(str(exc), **base)
    base["initial_background"] = "start" if bg is None else "video"
    cv_threads = cv2.getNumThreads()
    if conf.cv_threads > 0:
        cv2.setNumThreads(conf.cv_threads)
    try:
        return _track_video(video, conf, vi, base, fps, progress, max_threads, bg)
    finally:
        cv2.setNumThreads(cv_threads)


def _video_background(video: Path, vi: dict, background: np.ndarray | None, progress: bool) -> np.ndarray:
    """Full-range grey background [H x W] for TrackerConf.background "video": the given one
    (BGR or grey; InputError when its size is not the video's), else the temporal median of
    frames sampled over the whole video (as the frames stage does)."""
    if background is None:
        from webcam3d.frames import FramesConf, sample_video

        background = sample_video(str(video), FramesConf(), progress=progress)[1]
        log.info("%s: background sampled over the whole video", video)
    if background.shape[:2] != (vi["height"], vi["width"]):
        raise io.InputError(f"{video}: background is {background.shape[1]}x{background.shape[0]}, "
                            f"the video {vi['width']}x{vi['height']}")
    return background if background.ndim == 2 else cv2.cvtColor(background, cv2.COLOR_BGR2GRAY)


def _track_video(video: Path, conf: TrackerConf, vi: dict, base: dict, fps: float, progress: bool,
                 max_threads: int | None = None, background: np.ndarray | None = None) -> tuple[pd.DataFrame, dict]:
    """track_video after the input checks (same returns)."""
    from tqdm import tqdm

    t0, c0 = time.perf_counter(), time.process_time()  # tracking: all but the decode-only probe
    m0 = time.thread_time()
    det = Detector(conf, vi["width"], vi["height"])
    mapping = luma_mapping(video) if conf.decode_gray and conf.method != "csrt" else None
    use_gray = mapping is not None
    if use_gray:
        det.set_input_mapping(*mapping)
    base["decoded_as"] = "luma" if use_gray else "bgr"
    every = conf.detect_every if conf.method != "csrt" else 1
    n_threads, decode_ahead, seg_ahead = _threads(conf, max_threads)
    frames = read_frames(video, use_gray, conf.decode_threads, every)
    stages: list[Stage] = []
    src = frames
    if decode_ahead:
        src = Stage(frames, depth=8, name="decode")
        stages.append(src)
    base |= {"threads": n_threads, "decode_ahead": decode_ahead, "segment_ahead": seg_ahead}
    probe, bar = None, None
    try:
        # warm-up frames come from the one decoding pass: the first ones are kept and tracked after
        head = _head_frames(src, conf.warmup_frames, vi["width"] * vi["height"] * (1 if use_gray else 3))
        det.warmup(_warm_grays(head, conf.warmup_frames, det.lut if use_gray else None, use_gray), background)
        base |= {"open_px_used": det.open_px, "speck_fraction": det.speck_fraction, "detect_every": every}
        mt = MultiTracker(conf) if conf.method != "csrt" else None
        cs = CsrtTracks(conf) if conf.method == "csrt" else None
        bar = tqdm(total=vi["frames"] or None, disable=not progress, unit="frame", desc=f"track {video.name}")
        probe = DecodeProbe(video, conf.decode_probe_frames)
        base["probe_decode_threads"] = probe.threads
        size = (vi["height"], vi["width"])
        items = _segmented(itertools.chain(head, src), det, conf, use_gray, size, seg_ahead, stages)
        j, n_det, bad = _frame_loop(items, head, det, mt, cs, probe, bar, Paused(stages), conf, use_gray, size)
        if bad is not None:
            return _failed(f"{video}: {bad}", **base)
    finally:
        for st in reversed(stages):
            st.close()
        frames.close()
        if probe is not None:
            probe.close()
            bar.close()
    base["frames_processed"] = j
    thread_cpu = [st.cpu for st in stages]
    if j < conf.min_frames:
        return _failed(f"{video}: only {j} frames decoded; tracking needs at least {conf.min_frames}", **base)
    raw = mt.finish() if mt is not None else cs.finish()
    tracks, dropped = post_process(raw, fps, conf)
    base |= _throughput(j, t0, c0, m0, probe, thread_cpu)
    log.info(
        "%s: %d frames in %.1f s (%.0f frames/s; decode only %.0f frames/s, ratio %.2f), %d detections",
        video, j, base["seconds"], base["fps"], base["decode_fps"], base["fps_ratio"], n_det,
    )
    base |= {"n_detections": n_det, "n_segmented": det.n_seg, "n_raw_tracks": int(raw.track_id.nunique()), "dropped": dropped}
    base["background"] = det.background()
    if tracks.empty:
        why = "no detections (no motion)" if n_det == 0 else f"{n_det} detections but no track survived filtering"
        return _failed(f"{video}: no moving objects found: {why}", **base)
    n = int(tracks.track_id.nunique())
    log.info("%s: %d tracks (%d raw; dropped %s)", video, n, base["n_raw_tracks"], dropped)
    return TRACKS.validate(tracks), base | {"status": "ok", "reason": "", "n_tracks": n}


def _threads(conf: TrackerConf, max_threads: int | None) -> tuple[int, bool, bool]:
    """(threads used, decode ahead in a worker, segment ahead in a worker) for
    TrackerConf.threads capped at max_threads; decoding and the low-res segmentation run
    ahead in worker threads (Stage), paused while the decode-only probe is timed."""
    n_threads = conf.threads if max_threads is None else max(1, min(conf.threads, max_threads))
    decode_ahead = conf.reader_thread or n_threads >= 3 or (conf.method == "csrt" and n_threads >= 2)
    seg_ahead = n_threads >= 2 and conf.method != "csrt"
    return n_threads, decode_ahead, seg_ahead


def _segmented(frames, det: Detector, conf: TrackerConf, use_gray: bool, size: tuple[int, int], ahead: bool,
               stages: list[Stage]):
    """Iterator of (frame, grey, segmentation) over `frames`. With `ahead` a worker thread
    (a Stage, appended to `stages`) converts each frame of the video's `size` to grey and
    segments it (Detector.segment) on the frames the main loop segments; else grey and
    segmentation are None (computed in the main loop)."""
    if not ahead:
        return ((img, None, None) for img in frames)
    n_seg = itertools.count()

    def work(img):
        """Worker: (frame, grey, its segmentation or None) in the main loop's order."""
        if img is None or img.shape[:2] != size:
            return img, None, None
        gray = img if use_gray else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        segment = next(n_seg) % conf.segment_every == 0 or not conf.refine
        return img, gray, det.segment(gray) if segment else None

    stage = Stage(frames, work, depth=4, name="segment")
    stages.append(stage)
    return stage


def _frame_loop(items, head: list, det: Detector, mt: MultiTracker | None, cs: CsrtTracks | None, probe: DecodeProbe,
                bar, paused: Paused, conf: TrackerConf, use_gray: bool, size: tuple[int, int]) -> tuple[int, int, str | None]:
    """The pass over all frames (items: _segmented): each processed frame detected and
    handed to the tracker (MultiTracker mt, or CsrtTracks cs with detections every
    csrt_detect_every frames); the decode-only probe runs a chunk of 25 frames every 25
    frames while the worker threads are paused; buffered warm-up frames (`head`) are freed
    once tracked. Returns (frames seen, detections, why a frame was refused or None)."""
    j, n_det, n_proc = 0, 0, 0
    chunk = 25
    for img, gray, seg in items:
        if j % chunk == 0:
            with paused:
                probe.run(chunk)
        if img is None:  # decoded, not processed (detect_every)
            j += 1
            bar.update()
            continue
        if img.shape[:2] != size:
            return j, n_det, f"frame {j} has size {img.shape[1]}x{img.shape[0]}"
        if gray is None:
            gray = img if use_gray else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        if mt is not None:
            dets = det.detect(gray, segment=n_proc % conf.segment_every == 0, seg=seg)
            mt.step(j, dets, det.pixels() if conf.split_area_ratio > 0 else None)
            n_proc += 1
        else:
            dets = reported(det.detect(gray)) if j % conf.csrt_detect_every == 0 else None
            cs.step(j, img, dets)
        n_det += 0 if dets is None else len(dets)
        if j < len(head):
            head[j] = None  # free the buffered frame
        j += 1
        bar.update()
    return j, n_det, None


def _throughput(j: int, t0: float, c0: float, m0: float, probe: DecodeProbe, worker_cpu: list[float]) -> dict:
    """Throughput of a run over j frames that started at perf_counter t0, process_time c0
    and thread_time m0 (main thread), the probe's time left out: seconds, fps, the
    decode-only rate and their ratios; worker_cpu: the worker threads' CPU seconds."""
    seconds = time.perf_counter() - t0 - probe.seconds
    cpu = time.process_time() - c0 - probe.cpu
    achieved = j / seconds if seconds > 0 else float("nan")
    decode_fps = probe.fps
    # CPU time (all threads of this process) per frame: less sensitive to machine load
    cpu_ratio = (probe.cpu / probe.frames) / (cpu / j) if probe.frames and cpu > 0 and probe.cpu > 0 else float("nan")
    # the busiest thread's CPU time bounds the wall time on free cores (threads > 1)
    thread_cpu = [time.thread_time() - m0 - probe.thread_cpu, *worker_cpu]
    busiest = max(thread_cpu)
    busiest_ratio = (probe.cpu / probe.frames) / (busiest / j) if probe.frames and busiest > 0 and probe.cpu > 0 else float("nan")
    return {"seconds": seconds, "probe_seconds": probe.seconds, "probe_frames": probe.frames, "fps": achieved,
            "decode_fps": decode_fps, "fps_ratio": achieved / decode_fps, "cpu_seconds": cpu,
            "cpu_ratio": cpu_ratio, "thread_cpu_seconds": thread_cpu, "busiest_thread_ratio": busiest_ratio}


def main(
    conf: TrackerConf | dict | str | None,
    source: dict,
    output_tracks: str | Path,
    output_info: str | Path,
    progress: bool = True,
    threads: int | None = None,
    background: str | Path | None = None,
) -> tuple[np.ndarray | None, pd.DataFrame, tuple[int, int] | None]:
    """Rule entry: source is the camera's config entry ({video: path} or {tracks: path,
    width, height, fps}); writes tracks.parquet and tracks.json (info).
    threads: the cores granted to the rule; replaces TrackerConf.threads (at most 3).
    background: the frames stage's background.png (used with TrackerConf.background "video").
    Returns what the tracks figure is drawn from (webcam3d.report.tracks_figure.draw_tracks
    arguments): the tracker's full-res grey background (None for supplied tracks or when no
    frame was tracked), the tracks and the image size (width, height; None when unknown)."""
    if threads is not None and source.get("video"):
        conf = replace(make_conf(conf), threads=max(1, min(3, int(threads))))
    if source.get("tracks"):
        tracks, info, size = _supplied_tracks(source)
        figure_bg = None
    else:
        bg = io.read_image(background) if background else None
        tracks, info = track_video(source["video"], conf, progress=progress, fps=source.get("fps"), background=bg)
        figure_bg = info.pop("background", None)
        size = (info.get("width", 640), info.get("height", 480))
    if info.get("status") == "ok" and not tracks.empty:
        durations = tracks.groupby("track_id").frame.agg(lambda f: f.max() - f.min() + 1)
        fps = source.get("fps") or info.get("video_fps") or 25.0
        info["n_tracks_over_2s"] = int((durations / fps >= 2.0).sum())
    info["conf"] = asdict(make_conf(conf)) if info.get("method") != "supplied" else {}
    io.write_table(tracks, output_tracks, TRACKS)
    io.write_json(info, output_info)
    return figure_bg, tracks, size


def _supplied_tracks(source: dict) -> tuple[pd.DataFrame, dict, tuple[int, int] | None]:
    """The camera's supplied tracks (source: {tracks: path, width, height}): (tracks, info,
    image size (width, height) or None)."""
    t0 = time.perf_counter()
    try:
        tracks = io.read_supplied_tracks(source["tracks"])
        info = {"status": "ok", "reason": "", "method": "supplied", "n_tracks": int(tracks.track_id.nunique())}
    except io.InputError as exc:
        tracks, info = _failed(str(exc), method="supplied")
    info |= {"source": str(source["tracks"]), "seconds": time.perf_counter() - t0, "frames_processed": 0}
    size = (int(source["width"]), int(source["height"])) if source.get("width") and source.get("height") else None
    return tracks, info, size
