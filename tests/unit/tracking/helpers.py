"""Synthetic videos for the tracking tests: moving discs or shapes on a textured static
background with sensor noise, written as mp4v."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from webcam3d import io


def make_video(
    path: Path,
    *,
    n_frames: int = 80,
    size: tuple[int, int] = (240, 160),
    fps: float = 20.0,
    objects: list[dict] | None = None,
    noise: float = 3.0,
    seed: int = 0,
    occluder: tuple[int, int, int, int] | None = None,
    static_blob: tuple[int, int, int] | None = None,
) -> pd.DataFrame:
    """Write a video of discs moving on a textured background; return ground truth in the
    twins' visibility.parquet layout (camera, frame, object_id, x, y, x0, y0, x1, y1,
    visible_fraction), centres in COLMAP convention (pixel centres at +0.5).

    objects: dicts with p0 (x, y at frame 0), v (px/frame), r (radius px), colour (grey
    level), frames (first, last), optional bar (width, height: a box instead of a disc). occluder: x0, y0, x1, y1 of a static bar drawn over the
    objects. static_blob: x, y, r of a disc that appears two thirds of the way in and stays
    (a parked object)."""
    rng = np.random.default_rng(seed)
    w, h = size
    tex = rng.integers(60, 200, (h // 8 + 1, w // 8 + 1), dtype=np.uint8)
    bg = cv2.resize(tex, (w, h), interpolation=cv2.INTER_CUBIC)
    bg = cv2.GaussianBlur(bg, (5, 5), 1.0)
    if objects is None:
        objects = [
            {"p0": (20.0, 40.0), "v": (2.3, 0.4), "r": 7, "colour": 250, "frames": (0, n_frames - 1)},
            {"p0": (220.0, 120.0), "v": (-2.0, -0.7), "r": 6, "colour": 10, "frames": (5, n_frames - 1)},
        ]
    gt = []
    frames = []
    S = 16  # cv2 shift=4
    for j in range(n_frames):
        img = bg.copy()
        if static_blob is not None and j >= 2 * n_frames // 3:
            cv2.circle(img, (static_blob[0], static_blob[1]), static_blob[2], 255, -1)
        for oid, o in enumerate(objects):
            if not o["frames"][0] <= j <= o["frames"][1]:
                continue
            x = o["p0"][0] + o["v"][0] * j
            y = o["p0"][1] + o["v"][1] * j
            r = o["r"]
            hx, hy = (o["bar"][0] / 2, o["bar"][1] / 2) if "bar" in o else (r, r)
            if not (hx < x < w - hx and hy < y < h - hy):
                continue
            if "bar" in o:  # a box of bar = (width, height) pixels centred on (x, y)
                cv2.rectangle(img, (round((x - hx - 0.5) * S), round((y - hy - 0.5) * S)),
                              (round((x + hx - 0.5) * S), round((y + hy - 0.5) * S)), int(o["colour"]), -1, cv2.LINE_AA, 4)
            else:
                cv2.circle(img, (round((x - 0.5) * S), round((y - 0.5) * S)), r * S, int(o["colour"]), -1, cv2.LINE_AA, 4)
            vis = 1.0
            if occluder is not None:
                ox0, oy0, ox1, oy1 = occluder
                if ox0 - hx < x < ox1 + hx and oy0 - hy < y < oy1 + hy:
                    vis = 0.0
            gt.append((oid, j, x, y, x - hx, y - hy, x + hx, y + hy, vis))
        if occluder is not None:
            cv2.rectangle(img, occluder[:2], (occluder[2] - 1, occluder[3] - 1), 128, -1)
        noisy = np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)
        frames.append(cv2.cvtColor(noisy, cv2.COLOR_GRAY2BGR))
    io.write_video(path, frames, fps, size)
    cols = ["object_id", "frame", "x", "y", "x0", "y0", "x1", "y1", "visible_fraction"]
    df = pd.DataFrame(gt, columns=cols)
    df.insert(0, "camera", "cam0")
    return df


FAST = {"warmup_frames": 30, "decode_probe_frames": 0}


def moving_shape_video(path: Path, rects: list[tuple[int, int, int, int]], grey: int, noise: tuple[int, int],
                        seed: int) -> Path:
    """A 320 x 240 video of 150 frames: uniform noise in [noise) on which the rectangles
    (rows y0:y1, columns x0:x1 of frame 0) of grey level `grey` move right by 1 px/frame."""
    bg = np.random.default_rng(seed).integers(*noise, (240, 320)).astype(np.uint8)
    frames = []
    for f in range(150):
        img = bg.copy()
        for y0, y1, x0, x1 in rects:
            img[y0:y1, x0 + f:x1 + f] = grey
        frames.append(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    io.write_video(path, frames, 25.0, (320, 240))
    return path


def square(cx: float, cy: float, r: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Pixel indices of a 2r x 2r square centred on (cx, cy) (COLMAP: centre = index + 0.5)."""
    xs, ys = np.meshgrid(np.arange(int(cx) - r, int(cx) + r), np.arange(int(cy) - r, int(cy) + r))
    return xs.ravel(), ys.ravel()
