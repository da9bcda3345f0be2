"""All file-format knowledge: Parquet tables with schemas, JSON records, images, videos,
ground truth and user-supplied tracks. Library code elsewhere works on arrays and frames."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd

from webcam3d.camera import Camera, Intrinsics, Pose
from webcam3d.schemas import TableSchema


class InputError(ValueError):
    """Bad user input: the message names the file and the problem."""


# ---------------------------------------------------------------- tables and records
def write_table(df: pd.DataFrame, path: str | Path, schema: TableSchema) -> Path:
    schema.validate(df, str(path))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    df.reset_index(drop=True).to_parquet(path, index=False)
    return path


def read_table(path: str | Path, schema: TableSchema) -> pd.DataFrame:
    try:
        df = pd.read_parquet(path)
    except Exception as exc:  # noqa: BLE001 - re-raised with the file name
        raise InputError(f"{path}: cannot read Parquet table ({exc})") from exc
    return schema.validate(df, str(path))


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


def write_json(record: dict, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_jsonable(record), indent=2, allow_nan=False) + "\n")
    return path


def read_json(path: str | Path) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: cannot read JSON ({exc})") from exc


# ---------------------------------------------------------------- images and videos
def write_image(img: np.ndarray, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), img):
        raise OSError(f"{path}: could not write image")
    return path


def read_image(path: str | Path, gray: bool = False) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE if gray else cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f"{path}: cannot read image")
    return img


def video_info(path: str | Path) -> dict:
    """width, height, fps and frame count of a video; InputError if it cannot be opened."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: video file does not exist" if not path.exists() else f"{path}: is not a file")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise InputError(f"{path}: cannot open video (unknown or corrupt format)")
        info = {
            "width": int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)),
            "height": int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
            "fps": float(cap.get(cv2.CAP_PROP_FPS)),
            "frames": int(cap.get(cv2.CAP_PROP_FRAME_COUNT)),
        }
        ok, _ = cap.read()
        if not ok or info["width"] <= 0:
            raise InputError(f"{path}: video opens but no frame can be decoded")
    finally:
        cap.release()
    if info["frames"] <= 0:
        info["frames"] = count_frames(path)
    return info


def count_frames(path: str | Path) -> int:
    """Frames of a video whose container holds no frame count (an MJPEG stream such as a
    recorder segment): its packets, read without decoding (decoding every frame where the
    backend cannot); a JPEG image cut short at the end of an MJPEG stream is not counted."""
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
    try:
        if not cap.isOpened() or not cap.set(cv2.CAP_PROP_FORMAT, -1):  # -1: packets, undecoded
            cap.release()
            cap = cv2.VideoCapture(str(path))
        n = 0
        while cap.grab():
            n += 1
    finally:
        cap.release()
    with Path(path).open("rb") as fh:
        first = fh.read(2)
        fh.seek(max(0, Path(path).stat().st_size - 2))
        last = fh.read(2)
    jpeg_cut = first == b"\xff\xd8" and last != b"\xff\xd9"  # starts as JPEG, lacks the end-of-image marker
    return max(0, n - 1) if jpeg_cut else n


def iter_frames(path: str | Path, frames: set[int] | None = None, gray: bool = False):
    """Yield (frame_index, image) for every frame, or only the indices in `frames`."""
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise InputError(f"{path}: cannot open video")
    last = max(frames) if frames else None
    j = 0
    try:
        while True:
            if frames is not None and j not in frames:
                if not cap.grab():
                    break
            else:
                ok, img = cap.read()
                if not ok:
                    break
                yield j, (cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if gray else img)
            j += 1
            if last is not None and j > last:
                break
    finally:
        cap.release()


def write_video(path: str | Path, frames, fps: float, size: tuple[int, int], fourcc: str = "mp4v") -> int:
    """Write BGR frames (iterable) as a video; returns the number written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), float(fps), size)
    if not wr.isOpened():
        raise OSError(f"{path}: cannot open video writer ({fourcc})")
    n = 0
    try:
        for img in frames:
            wr.write(img)
            n += 1
    finally:
        wr.release()
    return n


# ---------------------------------------------------------------- ground truth
def camera_record(cam: Camera, fps: float, t0: float) -> dict:
    i = cam.intrinsics
    q = cam.pose.quat_wxyz
    return {
        "width": i.width,
        "height": i.height,
        "model": "SIMPLE_DIVISION",
        "params": i.params,
        "cam_from_world": dict(zip(("qw", "qx", "qy", "qz"), q)) | dict(zip(("tx", "ty", "tz"), cam.pose.t)),
        "fps": fps,
        "t0": t0,
    }


def camera_from_record(name: str, rec: dict) -> tuple[Camera, float, float]:
    """(Camera, fps, t0) from one entry of ground_truth/cameras.json."""
    if rec.get("model", "SIMPLE_DIVISION") != "SIMPLE_DIVISION":
        raise InputError(f"camera {name}: model {rec.get('model')} not supported (SIMPLE_DIVISION only)")
    f, cx, cy, k = rec["params"]
    p = rec["cam_from_world"]
    pose = Pose.from_quat_wxyz([p["qw"], p["qx"], p["qy"], p["qz"]], [p["tx"], p["ty"], p["tz"]])
    return Camera(name, Intrinsics(int(rec["width"]), int(rec["height"]), f, cx, cy, k), pose), rec["fps"], rec["t0"]


def read_gt_cameras(gt_dir: str | Path) -> dict[str, tuple[Camera, float, float]]:
    recs = read_json(Path(gt_dir) / "cameras.json")
    return {name: camera_from_record(name, rec) for name, rec in recs.items()}


def read_control_points(path: str | Path, cameras: dict[str, tuple[int, int] | None] | None = None) -> pd.DataFrame:
    """Control points CSV (point_id, camera, x, y), checked row by row (webcam3d.supplied)."""
    from webcam3d.supplied import read_control_points as read

    return read(path, cameras)


# ---------------------------------------------------------------- user-supplied tracks
def read_supplied_tracks(path: str | Path, width: int | None = None, height: int | None = None) -> pd.DataFrame:
    """Tracks a user supplies instead of video (CSV/Parquet/whitespace text with frame, x, y
    [, track_id]), checked row by row (webcam3d.supplied.read_tracks). Drone-style files
    (`frame x y`, optional header, `0 0` = missing, 1-based frames) load as they are."""
    from webcam3d.supplied import read_tracks

    return read_tracks(path, width, height)


# ---------------------------------------------------------------- reconstructions (COLMAP text model)
def write_colmap_text(out_dir: str | Path, cameras: list[dict], points: np.ndarray | None = None,
                      observations: list[list[tuple[int, np.ndarray]]] | None = None) -> Path:
    """COLMAP text model via pycolmap: one image `<name>.png` per camera.

    cameras: dicts with name, model, width, height, params, R (cam_from_world [3 x 3]), t [3].
    points [P x 3] (world); observations[p]: list of (camera index, distorted uv [2]).
    """
    import pycolmap  # after numpy/cv2 (module import order matters for cv2's PNG writer)
    from scipy.spatial.transform import Rotation

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rec = pycolmap.Reconstruction()
    kps: list[list[np.ndarray]] = [[] for _ in cameras]
    elems: list[list[tuple[int, int]]] = []
    if points is not None and observations is not None:
        for obs in observations:
            el = []
            for ci, uv in obs:
                el.append((ci, len(kps[ci])))
                kps[ci].append(np.asarray(uv, float))
            elems.append(el)
    for i, c in enumerate(cameras):
        cam = pycolmap.Camera(model=c["model"], width=int(c["width"]), height=int(c["height"]),
                              params=list(map(float, c["params"])), camera_id=i + 1)
        rec.add_camera_with_trivial_rig(cam)
        kp = np.array(kps[i]).reshape(-1, 2)
        img = pycolmap.Image(name=f"{c['name']}.png", camera_id=i + 1, image_id=i + 1, keypoints=kp)
        q = Rotation.from_matrix(np.asarray(c["R"], float)).as_quat()  # x y z w
        rec.add_image_with_trivial_frame(img, pycolmap.Rigid3d(pycolmap.Rotation3d(q), np.asarray(c["t"], float)))
    if points is not None and observations is not None:
        for X, el in zip(points, elems):
            tr = pycolmap.Track()
            for ci, k in el:
                tr.add_element(ci + 1, k)
            rec.add_point3D(np.asarray(X, float), tr, np.array([200, 200, 200], np.uint8))
    rec.write_text(str(out_dir))
    return out_dir
# ---------------------------------------------------------------- exports
_PLY_TYPES = {"f4": "float", "f8": "double", "u1": "uchar", "i4": "int", "u4": "uint", "i1": "char", "i2": "short", "u2": "ushort"}


def write_ply(
    path: str | Path,
    vertices: dict[str, np.ndarray],
    faces: np.ndarray | None = None,
    edges: np.ndarray | None = None,
    comments: tuple[str, ...] = (),
) -> Path:
    """Binary little-endian PLY (Meshlab, CloudCompare, Open3D read it).

    vertices: property name -> [N] array (x, y, z first; red, green, blue as uint8 for
    colours; any other float/int property such as object_id or t). faces: [F x 3] vertex
    indices (triangles). edges: [E x 2] vertex indices.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(vertices)
    if names[:3] != ["x", "y", "z"]:
        raise ValueError("write_ply: the first vertex properties must be x, y, z")
    n = len(vertices["x"])
    cols = []
    for name in names:
        a = np.asarray(vertices[name])
        if a.shape != (n,):
            raise ValueError(f"write_ply: property {name} has shape {a.shape}, expected ({n},)")
        if name in ("red", "green", "blue"):
            a = a.astype("<u1")
        elif a.dtype.kind == "f":
            a = a.astype("<f8" if name not in ("x", "y", "z") else "<f4")
        elif a.dtype.kind in "iub":
            a = a.astype("<i4")
        else:
            raise ValueError(f"write_ply: property {name} has unsupported dtype {a.dtype}")
        cols.append(a)
    dtype = np.dtype([(nm, c.dtype.str) for nm, c in zip(names, cols)])
    rec = np.empty(n, dtype)
    for nm, c in zip(names, cols):
        rec[nm] = c
    head = ["ply", "format binary_little_endian 1.0", *[f"comment {c}" for c in comments], f"element vertex {n}"]
    head += [f"property {_PLY_TYPES[dtype[nm].str[1:]]} {nm}" for nm in names]
    if faces is not None:
        faces = np.asarray(faces, np.int64).reshape(-1, 3)
        head += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    if edges is not None:
        edges = np.asarray(edges, np.int64).reshape(-1, 2)
        head += [f"element edge {len(edges)}", "property int vertex1", "property int vertex2"]
    head.append("end_header")
    with path.open("wb") as fh:
        fh.write(("\n".join(head) + "\n").encode("ascii"))
        fh.write(rec.tobytes())
        if faces is not None:
            frec = np.empty(len(faces), np.dtype([("n", "u1"), ("v", "<i4", (3,))]))
            frec["n"] = 3
            frec["v"] = faces
            fh.write(frec.tobytes())
        if edges is not None:
            fh.write(edges.astype("<i4").tobytes())
    return path


def read_ply_vertices(path: str | Path) -> pd.DataFrame:
    """Vertices of a binary little-endian PLY written by write_ply (for tests and tools)."""
    path = Path(path)
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    lines = data[:end].decode("ascii").splitlines()
    inv = {v: k for k, v in _PLY_TYPES.items()}
    props, n, in_vertex = [], 0, False
    for line in lines:
        parts = line.split()
        if parts[:2] == ["element", "vertex"]:
            n, in_vertex = int(parts[2]), True
        elif parts and parts[0] == "element":
            in_vertex = False
        elif in_vertex and parts[0] == "property":
            props.append((parts[2], "<" + inv[parts[1]]))
    rec = np.frombuffer(data, np.dtype(props), count=n, offset=end)
    return pd.DataFrame({nm: rec[nm] for nm, _ in props})
