"""The tracks figure (tracks.png): every track's path drawn on the tracker's background."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from webcam3d import io


def draw_tracks(background: np.ndarray | None, tracks: pd.DataFrame, size: tuple[int, int] | None = None) -> np.ndarray:
    """BGR image of the tracks (one colour per track, start marked) on the background
    (grey or BGR; None gives a grey canvas of `size` = (width, height))."""
    if background is None:
        w, h = size or (int(tracks.x.max() + 10) if len(tracks) else 640, int(tracks.y.max() + 10) if len(tracks) else 480)
        img = np.full((h, w, 3), 64, np.uint8)
    else:
        img = cv2.cvtColor(background, cv2.COLOR_GRAY2BGR) if background.ndim == 2 else background.copy()
    rng = np.random.default_rng(0)
    for tid, g in tracks.groupby("track_id"):
        col = tuple(int(v) for v in rng.integers(60, 256, 3))
        pts = np.round((g[["x", "y"]].to_numpy() - 0.5) * 4).astype(np.int32)
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, col, 1, cv2.LINE_AA, shift=2)
        cv2.circle(img, tuple(int(v) for v in pts[0] // 4), 3, col, -1)
        cv2.putText(img, str(tid), tuple(int(v) for v in pts[0] // 4 + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, col, 1)
    return img


def main(background: np.ndarray | None, tracks: pd.DataFrame, size: tuple[int, int] | None,
         output_png: str | Path) -> Path:
    """Write draw_tracks(background, tracks, size) (what webcam3d.tracking.main returns) to
    output_png."""
    io.write_image(draw_tracks(background, tracks, size), output_png)
    return Path(output_png)
