"""Shared fixtures: repository paths, the real data folder, tiny synthetic videos."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
SHARED = REPO.parent / "shared"
REAL = SHARED / "data" / "real"


def real_data(*parts: str) -> Path:
    """Path inside ../shared/data/real, or skip the test with the reason."""
    p = REAL.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"real data not available: {p} (needs ../shared beside the repository)")
    return p


def write_moving_square_video(path: Path, n_frames: int = 40, fps: float = 10.0, size=(160, 120), shift: int = 0, seed: int = 0) -> Path:
    import cv2

    w, h = size
    rng = np.random.default_rng(seed)
    bg = rng.integers(0, 255, (h, w, 3), dtype=np.uint8)
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w, h))
    for j in range(n_frames):
        img = bg.copy()
        x = 10 + 3 * j + shift
        cv2.rectangle(img, (x, h // 2 - 5), (x + 10, h // 2 + 5), (0, 0, 255), -1)
        wr.write(img)
    wr.release()
    return path


@pytest.fixture
def tiny_videos(tmp_path):
    return [write_moving_square_video(tmp_path / f"cam{i}.mp4", shift=5 * i, seed=0) for i in range(2)]
