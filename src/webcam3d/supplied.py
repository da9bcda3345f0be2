"""Files a user supplies besides videos: tracks (instead of a video), control points and a
ground-truth folder. Each reader checks every row and raises io.InputError whose message has
one line per problem, naming the file and the line (text) or row (Parquet); the workflow
calls them before the first job (webcam3d.config) and the stages read through them.

Tracks: CSV, whitespace-separated text or Parquet with frame, x, y [, track_id] (text: an
optional header line; a header of known column names sets the column order). A row with
x = y = 0 is a missing detection and is skipped. Control points: CSV with a header naming
point_id, camera, x, y; a point id is any text (integer ids stay integers).
"""

from __future__ import annotations

import csv
import math
import re
from collections.abc import Collection, Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from webcam3d.io import InputError, camera_from_record, read_json, read_table
from webcam3d.schemas import CONTROL_POINTS, OBJECTS, POINTS3D, TableSchema

MAX_FRAME = 100_000_000  # frame indices above this are refused (more than 38 days at 30 fps)
MAX_LINES = 5  # problems listed one per line; the rest are counted on one more line
TRACK_COLUMNS = ("frame", "x", "y", "track_id", "w", "h", "score")
_INT_TEXT = re.compile(r"^(0|-?[1-9][0-9]*)$")


class Problems:
    """Problems found in one file: (row order key, where, what)."""

    def __init__(self, path: str | Path):
        self.path = str(path)
        self.items: list[tuple[int, str, str]] = []

    def add(self, order: int, where: str, what: str) -> None:
        self.items.append((order, where, what))

    def raise_any(self) -> None:
        if not self.items:
            return
        items = sorted(self.items, key=lambda i: i[0])
        lines = [f"{self.path}{' ' + w if w else ''}: {what}" for _, w, what in items[:MAX_LINES]]
        if len(items) > MAX_LINES:
            lines.append(f"{self.path}: {len(items) - MAX_LINES} more problems like these")
        raise InputError("\n".join(lines))


def _num(v: float) -> str:
    return f"{v:g}"


# ---------------------------------------------------------------- tracks
def read_tracks(path: str | Path, width: int | None = None, height: int | None = None) -> pd.DataFrame:
    """The tracks of a camera that supplies them instead of a video: track_id, frame, x, y, w,
    h, score, sorted by track and frame (track_id 0 when the file has none; w = h = 0 and
    score 1 unless given). With width and height, positions must lie in the image (give or
    take 1 % of its size). InputError, one line per problem, otherwise."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: tracks file does not exist" if not path.exists() else f"{path}: is not a file")
    problems = Problems(path)
    cols, labels = _parquet_columns(path, problems) if path.suffix == ".parquet" else _text_columns(path, problems)
    problems.raise_any()
    keep = _check_tracks(cols, labels, width, height, problems)
    problems.raise_any()
    n = int(keep.sum())
    out = pd.DataFrame({
        "track_id": cols["track_id"][keep].astype(np.int64) if "track_id" in cols else np.zeros(n, np.int64),
        "frame": cols["frame"][keep].astype(np.int64),
        "x": cols["x"][keep].astype(float),
        "y": cols["y"][keep].astype(float),
        "w": cols["w"][keep].astype(float) if "w" in cols else np.zeros(n),
        "h": cols["h"][keep].astype(float) if "h" in cols else np.zeros(n),
        "score": cols["score"][keep].astype(float) if "score" in cols else np.ones(n),
    })
    return out.sort_values(["track_id", "frame"]).reset_index(drop=True)


def _text_columns(path: Path, problems: Problems) -> tuple[dict[str, np.ndarray], list[str]]:
    """Columns of a text tracks file and the line label of each data row."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text file (expected lines of frame x y [track_id], CSV or .parquet)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read ({exc.strerror})") from None
    names: list[str] | None = None
    header_seen = False
    rows, labels = [], []
    for n, raw in enumerate(text.splitlines(), 1):
        parts = raw.replace(",", " ").split()
        if not parts or parts[0].startswith("#"):
            continue
        try:
            values = [float(v) for v in parts]
        except ValueError:
            if not rows and not header_seen:  # the first line that is not numbers is a header
                header_seen = True
                lower = [p.lower() for p in parts]
                if set(lower) <= set(TRACK_COLUMNS) and {"frame", "x", "y"} <= set(lower) and len(set(lower)) == len(lower):
                    names = lower
                continue
            problems.add(n, f"line {n}", f"not numbers ({raw.strip()[:60]!r})")
            continue
        if names is None:
            names = list(TRACK_COLUMNS[: len(values)]) if len(values) in (3, 4) else None
            if names is None:
                problems.add(n, f"line {n}", f"{len(values)} values, expected 3 or 4 (frame x y [track_id])")
                continue
        if len(values) != len(names):
            problems.add(n, f"line {n}", f"{len(values)} values, expected {len(names)} ({' '.join(names)})")
            continue
        rows.append(values)
        labels.append(f"line {n}")
    if not rows and not problems.items:
        problems.add(0, "", "no data rows (expected lines of frame x y [track_id])")
    data = np.array(rows, float).reshape(-1, len(names or "fxy"))
    return {c: data[:, i] for i, c in enumerate(names or ("frame", "x", "y"))}, labels


def _parquet_columns(path: Path, problems: Problems) -> tuple[dict[str, np.ndarray], list[str]]:
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # noqa: BLE001 - re-raised with the file name
        raise InputError(f"{path}: cannot read Parquet table ({exc})") from None
    if not {"frame", "x", "y"} <= set(df.columns):
        raise InputError(f"{path}: needs columns frame, x, y (has {', '.join(map(str, df.columns))})")
    cols = {}
    for c in TRACK_COLUMNS:
        if c in df:
            if not (pd.api.types.is_numeric_dtype(df[c]) and not pd.api.types.is_bool_dtype(df[c])):
                problems.add(0, f"column {c}", f"is not numeric ({df[c].dtype})")
                continue
            cols[c] = df[c].to_numpy(float, na_value=np.nan)
    if not len(df):
        problems.add(0, "", "no data rows")
    return cols, [f"row {i + 1}" for i in range(len(df))]


def _check_tracks(cols: dict[str, np.ndarray], labels: list[str], width: int | None, height: int | None,
                  problems: Problems) -> np.ndarray:
    """Every row's values; returns the rows to keep (all but missing detections x = y = 0)."""
    x, y = cols["x"], cols["y"]
    missing = (x == 0) & (y == 0)

    def each(bad: np.ndarray, what) -> None:
        for i in np.flatnonzero(bad):
            problems.add(i, labels[i], what(i))

    for c in ("frame", "track_id"):
        if c in cols:
            v = cols[c]
            each(~np.isfinite(v), lambda i, c=c, v=v: f"{c} is {_num(v[i])} (not a finite number)")
            fin = np.where(np.isfinite(v), v, 0.0)
            each(fin != np.floor(fin), lambda i, c=c, v=v: f"{c} {_num(v[i])} is not a whole number")
            if c == "frame":
                each(fin < 0, lambda i, v=v: f"frame {_num(v[i])} is negative")
                each(fin > MAX_FRAME, lambda i, v=v: f"frame {_num(v[i])} is implausibly large (at most {MAX_FRAME})")
            else:
                each(np.abs(fin) > 2**53, lambda i, v=v: f"track_id {_num(v[i])} is too large")
    for c in ("x", "y", "w", "h", "score"):
        if c in cols:
            v = cols[c]
            each(~np.isfinite(v), lambda i, c=c, v=v: f"{c} is {_num(v[i])} (not a finite number)")
            if c in ("w", "h"):
                each(np.isfinite(v) & (v < 0), lambda i, c=c, v=v: f"{c} {_num(v[i])} is negative")
    for c, size in (("x", width), ("y", height)):
        if size:
            v, tol = cols[c], 0.01 * size + 1.0
            out = np.isfinite(v) & ~missing & ((v < -tol) | (v > size + tol))
            each(out, lambda i, c=c, v=v, size=size: f"{c} = {_num(v[i])} is outside the image (0 to {size} px)")
    keep = ~missing
    if not problems.items:
        _check_duplicates(cols, labels, keep, problems)
        if not keep.any():
            problems.add(0, "", "no detections (every row is a missing detection, x = y = 0)")
    return keep


def _check_duplicates(cols: dict[str, np.ndarray], labels: list[str], keep: np.ndarray, problems: Problems) -> None:
    """Each (track_id, frame) at most once among the kept rows; without a track_id column the
    file holds one object, one row per frame."""
    rows = np.flatnonzero(keep)
    tid = cols["track_id"][rows] if "track_id" in cols else np.zeros(len(rows))
    key = pd.DataFrame({"t": tid, "f": cols["frame"][rows]})
    dup = key.duplicated(keep="first").to_numpy()
    if not dup.any():
        return
    first = key.drop_duplicates(keep="first").reset_index().set_index(["t", "f"])["index"]
    if "track_id" not in cols:
        i = int(np.flatnonzero(dup)[0])
        j = int(first[(key.t[i], key.f[i])])
        problems.add(rows[j], "", f"{int(dup.sum())} rows repeat the frame of an earlier row (frame "
                     f"{_num(key.f[i])} on {labels[rows[j]]} and {labels[rows[i]]}): a file without a track_id "
                     "column holds one object, one row per frame; give several objects a track_id column "
                     "(frame x y track_id) or one file each")
        return
    for i in np.flatnonzero(dup):
        j = int(first[(key.t[i], key.f[i])])
        problems.add(rows[i], labels[rows[i]], f"frame {_num(key.f[i])} of track {_num(key.t[i])} "
                     f"repeats {labels[rows[j]]}")


# ---------------------------------------------------------------- control points
def read_control_points(path: str | Path, cameras: Mapping[str, tuple[int, int] | None] | None = None) -> pd.DataFrame:
    """Control points: point_id (int64 when every id is an integer, else text), camera, x, y
    (distorted px) and any further columns of the CSV. cameras: {name: (width, height) or
    None}, the dataset's cameras; given, every row must name one and lie in its image."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: control points file does not exist" if not path.exists() else f"{path}: is not a file")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (UnicodeDecodeError, OSError) as exc:
        raise InputError(f"{path}: cannot read control points CSV ({exc})") from None
    problems = Problems(path)
    _check_control_points(text, cameras, problems)
    problems.raise_any()
    df = pd.read_csv(path, dtype={"point_id": str})
    df["point_id"] = df.point_id.str.strip()
    df["camera"] = df.camera.astype(str).str.strip()
    if df.point_id.map(lambda s: bool(_INT_TEXT.match(s))).all():
        df["point_id"] = df.point_id.astype(np.int64)
    return CONTROL_POINTS.validate(df, str(path))


def _check_control_points(text: str, cameras: Mapping[str, tuple[int, int] | None] | None, problems: Problems) -> None:
    header, seen, n_rows = None, {}, 0
    for n, row in enumerate(csv.reader(text.splitlines()), 1):
        if not any(f.strip() for f in row):
            continue
        if header is None:
            header = [f.strip() for f in row]
            need = [c for c in ("point_id", "camera", "x", "y") if c not in header]
            if need:
                problems.add(n, f"line {n}", f"the header needs columns point_id, camera, x, y (missing {', '.join(need)})")
                return
            continue
        n_rows += 1
        where = f"line {n}"
        if len(row) != len(header):
            problems.add(n, where, f"{len(row)} fields, the header has {len(header)}")
            continue
        rec = {h: f.strip() for h, f in zip(header, row)}
        pid, cam = rec["point_id"], rec["camera"]
        if not pid:
            problems.add(n, where, "empty point_id")
        if cameras is not None and cam not in cameras:
            problems.add(n, where, f"camera {cam!r} is not one of the dataset's cameras ({', '.join(sorted(cameras))})")
        xy = []
        for c in ("x", "y"):
            try:
                v = float(rec[c])
            except ValueError:
                problems.add(n, where, f"{c} {rec[c]!r} is not a number")
                continue
            if not math.isfinite(v):
                problems.add(n, where, f"{c} is {rec[c]} (not a finite number)")
            xy.append(v)
        size = (cameras or {}).get(cam)
        if size and len(xy) == 2 and all(map(math.isfinite, xy)):
            (w, h), (x, y) = size, xy
            if not (0 <= x <= w and 0 <= y <= h):
                problems.add(n, where, f"({_num(x)}, {_num(y)}) is outside camera {cam}'s {w} x {h} image")
        if pid and (pid, cam) in seen:
            problems.add(n, where, f"point {pid!r} of camera {cam} repeats line {seen[(pid, cam)]}")
        seen.setdefault((pid, cam), n)
    if header is None or (n_rows == 0 and not problems.items):
        problems.add(0, "", "no control points (expected a header point_id,camera,x,y and one row per point and camera)")


# ---------------------------------------------------------------- ground truth
_RECORD_NUMBERS = ("width", "height", "fps", "t0")
_POSE_KEYS = ("qw", "qx", "qy", "qz", "tx", "ty", "tz")


def check_ground_truth(gt_dir: str | Path, cameras: Collection[str]) -> None:
    """A ground-truth folder: cameras.json ({camera: record}, io.camera_record's layout) naming
    at least one of `cameras`, and objects.parquet / points3d.parquet when present, all values
    finite. InputError, one line per problem, otherwise."""
    gt = Path(gt_dir)
    if not gt.exists():
        raise InputError(f"{gt}: ground-truth folder does not exist")
    if not gt.is_dir():
        raise InputError(f"{gt}: is not a folder (a ground-truth folder holds cameras.json and objects.parquet)")
    if not (gt / "cameras.json").is_file():
        raise InputError(f"{gt}: has no cameras.json (the ground-truth cameras)")
    recs = read_json(gt / "cameras.json")
    problems = Problems(gt / "cameras.json")
    if not isinstance(recs, dict):
        raise InputError(f"{gt / 'cameras.json'}: expected {{camera name: record}}, got {type(recs).__name__}")
    for k, (name, rec) in enumerate(recs.items()):
        why = _camera_record_problem(name, rec)
        if why:
            problems.add(k, f"camera {name}", why)
    if recs and not set(recs) & set(cameras):
        problems.add(len(recs), "", f"names none of the dataset's cameras ({', '.join(sorted(cameras))})")
    problems.raise_any()
    _check_gt_table(gt / "objects.parquet", OBJECTS)
    _check_gt_table(gt / "points3d.parquet", POINTS3D)


def _camera_record_problem(name: str, rec) -> str | None:
    if not isinstance(rec, dict):
        return "is not a record"
    missing = [k for k in (*_RECORD_NUMBERS, "params", "cam_from_world") if k not in rec]
    missing += [f"cam_from_world.{k}" for k in _POSE_KEYS if isinstance(rec.get("cam_from_world"), dict)
                and k not in rec["cam_from_world"]]
    if missing:
        return f"missing {', '.join(missing)}"
    params = rec["params"]
    if not isinstance(params, list) or len(params) != 4:
        return "params must be [f, cx, cy, k]"
    values = {k: rec[k] for k in _RECORD_NUMBERS} | dict(zip(("f", "cx", "cy", "k"), params))
    values |= {k: rec["cam_from_world"][k] for k in _POSE_KEYS}
    for k, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            return f"{k} is {v!r} (not a finite number)"
    if values["width"] < 1 or values["height"] < 1 or values["width"] != int(values["width"]):
        return f"width and height must be positive integers (got {values['width']!r} x {values['height']!r})"
    if values["f"] <= 0 or values["fps"] <= 0:
        return "f and fps must be positive"
    try:
        camera_from_record(name, rec)
    except (InputError, ValueError) as exc:
        return str(exc)
    return None


def _check_gt_table(path: Path, schema: TableSchema) -> None:
    """A ground-truth table, when present: readable, the schema's columns, finite numbers."""
    if not path.exists():
        return
    try:
        df = read_table(path, schema)
    except ValueError as exc:  # InputError (unreadable) or the schema's (columns, dtypes)
        raise InputError(str(exc) if str(path) in str(exc) else f"{path}: {exc}") from None
    problems = Problems(path)
    for c, kind in schema.columns.items():
        if kind == "f":
            for i in np.flatnonzero(~np.isfinite(df[c].to_numpy(float, na_value=np.nan))):
                problems.add(i, f"row {i + 1}", f"{c} is {_num(df[c].iloc[i])} (not a finite number)")
    problems.raise_any()
