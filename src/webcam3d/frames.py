"""Per camera: its facts (size, fps, frame count), and for a camera with a video, frames
sampled evenly over it and a clean static background (temporal median of the samples: moving
objects vanish where they cover a pixel less than half of the time)."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
from tqdm import tqdm

from webcam3d.io import InputError, iter_frames, video_info

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class FramesConf:
    n_samples: int = 60  # frames sampled evenly over the video
    min_frames: int = 10  # fewer frames than this: InputError

    @classmethod
    def from_dict(cls, d: dict | None) -> "FramesConf":
        return cls(**(d or {}))


def sample_indices(n_frames: int, n_samples: int) -> np.ndarray:
    """Evenly spaced frame indices [n] in [0, n_frames), unique, sorted."""
    if n_frames <= 0:
        return np.zeros(0, dtype=np.int64)
    return np.unique(np.linspace(0, n_frames - 1, min(n_samples, n_frames)).round().astype(np.int64))


def median_image(stack: np.ndarray, rows: int = 64) -> np.ndarray:
    """Per-pixel median of a stack [n x H x W x C] of uint8 images, rounded to uint8, computed
    in strips of `rows` image rows so that only one strip is ever copied."""
    out = np.empty(stack.shape[1:], np.uint8)
    for r in range(0, stack.shape[1], rows):
        out[r : r + rows] = np.median(stack[:, r : r + rows], axis=0).round().astype(np.uint8)
    return out


def peak_memory_mb(width: int, height: int, conf: FramesConf, channels: int = 3) -> int:
    """Memory (MB) a frames job needs for a video of this size: the sampled frames held at once
    (conf.n_samples x width x height x channels bytes, plus 5 % for the decoder) and 500 MB for
    the interpreter and its libraries (measured peaks: docs/benchmarks/workflow.md)."""
    return int(500 + 1.05 * conf.n_samples * width * height * channels / 2**20)


def video_fps(video: str, fps: float | None, info: dict) -> float:
    """The camera's frame rate: `fps` when given, else the container's (info from video_info)."""
    fps = float(fps or info["fps"])
    if not fps > 0:
        raise InputError(f"{video}: frame rate unknown; give `fps:` for this camera")
    return fps


def sample_video(video: str, conf: FramesConf, fps: float | None = None, progress: bool = True):
    """-> (frames table [frame, t], background BGR uint8 [H x W x 3], info dict).

    t = frame / fps on the camera's own clock; fps from the container unless given."""
    t0 = time.perf_counter()
    info = video_info(video)
    fps = video_fps(video, fps, info)
    n = info["frames"]
    if n < conf.min_frames:
        raise InputError(f"{video}: only {n} frames, at least {conf.min_frames} needed")
    idx = sample_indices(n, conf.n_samples)
    stack, got = None, []
    for j, img in tqdm(iter_frames(video, set(idx.tolist())), total=len(idx), disable=not progress, desc="sampling"):
        if stack is None:
            stack = np.empty((len(idx), *img.shape), img.dtype)
        if img.shape != stack.shape[1:]:
            raise InputError(f"{video}: frame {j} is {img.shape[1]}x{img.shape[0]}, the first sampled frame "
                             f"{stack.shape[2]}x{stack.shape[1]}: the frame size changes within the video")
        stack[len(got)] = img
        got.append(j)
    if len(got) < min(conf.min_frames, len(idx)):
        raise InputError(f"{video}: only {len(got)} of {len(idx)} sampled frames could be decoded")
    background = median_image(stack[: len(got)])
    frames = pd.DataFrame({"frame": np.asarray(got, dtype=np.int64), "t": np.asarray(got) / fps})
    info |= {
        "fps": fps,
        "container_fps": info["fps"],
        "duration": n / fps,
        "n_samples": len(got),
        "background": "temporal median",
        "seconds": time.perf_counter() - t0,
    }
    log.info("%s: %d frames, sampled %d, %.1f s", video, n, len(got), info["seconds"])
    return frames, background, info


def camera_facts(camera: dict) -> dict:
    """Facts of one camera entry (video or supplied tracks; fps, width, height overrides):
    width, height, fps, frames, duration and `images` (whether it has images: a camera that
    supplies only tracks has none, webcam3d.sources). A video is probed, not decoded."""
    from webcam3d.io import read_supplied_tracks
    from webcam3d.sources import NO_IMAGES

    if camera.get("video"):
        video = camera["video"]
        info = video_info(video)
        fps = video_fps(video, camera.get("fps"), info)
        return info | {"fps": fps, "container_fps": info["fps"], "duration": info["frames"] / fps, "images": True}
    tracks = read_supplied_tracks(camera["tracks"])
    width, height, fps = int(camera["width"]), int(camera["height"]), float(camera["fps"])
    n = int(tracks["frame"].max()) + 1 if len(tracks) else 0
    return {"width": width, "height": height, "fps": fps, "frames": n, "duration": n / fps, "images": False,
            "background": NO_IMAGES}
