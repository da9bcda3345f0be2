"""One schema per Parquet artefact, checked on write and on read (webcam3d.io).

A schema maps column name -> numpy dtype kind: "i" integer, "f" float, "U" string, "b" bool,
"id" an identifier (integer or string).
Extra columns are allowed (documented per table); missing columns or wrong kinds are errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd


@dataclass(frozen=True)
class TableSchema:
    name: str
    columns: dict[str, str]

    def validate(self, df: pd.DataFrame, source: str = "") -> pd.DataFrame:
        where = f" in {source}" if source else ""
        missing = [c for c in self.columns if c not in df.columns]
        if missing:
            raise ValueError(f"{self.name} table{where}: missing columns {missing}")
        for col, kind in self.columns.items():
            actual = df[col].dtype
            ok = {
                "i": pd.api.types.is_integer_dtype(actual),
                "f": pd.api.types.is_float_dtype(actual) or pd.api.types.is_integer_dtype(actual),
                "U": pd.api.types.is_string_dtype(actual) or pd.api.types.is_object_dtype(actual),
                "b": pd.api.types.is_bool_dtype(actual),
                "id": (pd.api.types.is_integer_dtype(actual) or pd.api.types.is_string_dtype(actual)
                       or pd.api.types.is_object_dtype(actual)),
            }[kind]
            if not ok and len(df):
                raise ValueError(f"{self.name} table{where}: column {col!r} has dtype {actual}, expected kind {kind!r}")
        return df


FRAMES = TableSchema("frames", {"frame": "i", "t": "f"})
"""Sampled frames of one camera: frame index in the video, t = frame / fps (camera clock, s)."""

TRACKS = TableSchema(
    "tracks", {"track_id": "i", "frame": "i", "x": "f", "y": "f", "w": "f", "h": "f", "score": "f"}
)
"""2D trajectories: centre x, y and box w, h in distorted pixels."""

OBJECTS = TableSchema("objects", {"object_id": "i", "kind": "U", "t": "f", "x": "f", "y": "f", "z": "f"})
"""Ground-truth 3D object centres on the world clock (metres, seconds)."""

CONTROL_POINTS = TableSchema("control_points", {"point_id": "id", "camera": "U", "x": "f", "y": "f"})
"""Control points in distorted pixels (CSV, DESIGN.md input contract); a point id is any text
(integer ids are read as integers)."""

MATCHES = TableSchema("matches", {"xa": "f", "ya": "f", "xb": "f", "yb": "f", "score": "f"})
"""Point correspondences between cameras a and b of a pair, distorted pixels."""

CAMERAS = TableSchema(
    "cameras",
    {
        "camera": "U",
        "width": "i",
        "height": "i",
        "model": "U",
        "qw": "f",
        "qx": "f",
        "qy": "f",
        "qz": "f",
        "tx": "f",
        "ty": "f",
        "tz": "f",
        "alpha": "f",
        "beta": "f",
        "fps": "f",
    },
)
"""Reconstructed cameras (cam_from_world); `params` is a list column of model parameters."""

TRAJECTORIES = TableSchema("trajectories", {"object_id": "i", "t": "f", "x": "f", "y": "f", "z": "f"})
"""Reconstructed 3D trajectories, t in seconds on the reference clock."""

ALL = {s.name: s for s in (FRAMES, TRACKS, OBJECTS, CONTROL_POINTS, MATCHES, CAMERAS, TRAJECTORIES)}

MATCHING_SUMMARY = TableSchema(
    "matching_summary",
    {"pair": "U", "matcher": "U", "estimator": "U", "tentative": "i", "verified": "i", "status": "U",
     "confidence": "f", "reason": "U"},
)
"""One row per camera pair, matcher and estimator (paper Table 2 layout): tentative and
verified match counts, reliability status/confidence/reason of the verification."""


VISIBILITY = TableSchema(
    "visibility",
    {
        "camera": "U",
        "frame": "i",
        "object_id": "i",
        "x": "f",
        "y": "f",
        "x0": "f",
        "y0": "f",
        "x1": "f",
        "y1": "f",
        "visible_fraction": "f",
    },
)
"""Synthetic ground truth: objects drawn in each frame of each camera. x, y: projected centre
(distorted px); x0 y0 x1 y1: bbox of the visible rendered mask (pixel edges, NaN when fully
occluded); visible_fraction: visible sub-pixel samples / samples the object would cover with
no occluders (in-image part). Extra column `pixels`: visible area in pixels."""

POINTS3D = TableSchema("points3d", {"point_id": "id", "x": "f", "y": "f", "z": "f"})
"""Ground truth: 3D positions (world, m) of the control points, by their point_id."""

RECORDING = TableSchema("recording", {"segment": "i", "frame": "i", "wall_time": "f"})
"""Per-frame receive times of a stream recording (webcam3d.app.record): frame = index within the
MJPEG segment, wall_time = Unix seconds on the recording machine's clock. Extra columns:
index (frame number over the whole recording), connection (0 = first connection)."""

# Every schema above, by name. Computed so that adding a schema is a one-place change.
ALL = {v.name: v for v in list(globals().values()) if isinstance(v, TableSchema)}
