"""Building TRACKS tables (webcam3d.schemas.TRACKS) from tracker rows."""

from __future__ import annotations

import numpy as np
import pandas as pd

from webcam3d.schemas import TRACKS


def empty_tracks() -> pd.DataFrame:
    """A TRACKS table without rows."""
    return pd.DataFrame(
        {c: pd.Series(dtype=np.int64 if k == "i" else float) for c, k in TRACKS.columns.items()}
    )


def rows_to_table(rows: dict[int, list[tuple]], score: float = 1.0) -> pd.DataFrame:
    """Table from {track id: [(frame, x, y, w, h)]}."""
    parts = [np.column_stack([np.full(len(rr), tid, float), np.asarray(rr, float)]) for tid, rr in rows.items() if rr]
    return array_to_table(np.concatenate(parts), score) if parts else empty_tracks()


def array_to_table(a: np.ndarray, score: float = 1.0) -> pd.DataFrame:
    """Table from rows [N x 6] track id, frame, x, y, w, h, sorted by track and frame."""
    df = pd.DataFrame(
        {
            "track_id": a[:, 0].astype(np.int64),
            "frame": a[:, 1].astype(np.int64),
            "x": a[:, 2],
            "y": a[:, 3],
            "w": a[:, 4],
            "h": a[:, 5],
            "score": score,
        }
    )
    return df.sort_values(["track_id", "frame"]).reset_index(drop=True)
