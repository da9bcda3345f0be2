"""Export a reconstruction directory (DESIGN.md output contract) to plain formats.

Writes into OUT_DIR (only what the inputs allow; `export.json` lists what was written and why
anything was skipped):
    points.ply          static 3D points, RGB colour (Meshlab, CloudCompare, Open3D)
    points.csv          point3D_id, x, y, z, red, green, blue, error, track_length
    cameras.ply         one frustum per camera: centre + 4 image corners at depth `size`,
                        4 side triangles and 8 edges, coloured per camera
    cameras.csv         camera, centre_x/y/z, cam_from_world quaternion + translation,
                        model, params, alpha, beta, fps
    trajectories.csv    object_id, t, x, y, z (t in s on the reference clock)
    trajectories.parquet  the same table (TRAJECTORIES schema)
    trajectories.ply    trajectory samples as points, coloured by object, with object_id, t
    colmap/             copy of sparse/ (COLMAP text model)
    README.txt          what each file is
"""

from __future__ import annotations

import json
import logging
import shutil
from pathlib import Path

import cv2  # numpy and cv2 before pycolmap
import numpy as np
import pandas as pd

from webcam3d.camera import Intrinsics, Pose
from webcam3d.io import InputError, read_table, write_json, write_ply, write_table
from webcam3d.schemas import CAMERAS, TRAJECTORIES

log = logging.getLogger(__name__)

README = __doc__.split("\n\n", 1)[1]


def palette(i: np.ndarray | int) -> np.ndarray:
    """Distinct RGB uint8 colours [N x 3] for integer ids (golden-angle hues)."""
    i = np.atleast_1d(np.asarray(i, np.int64))
    hsv = np.stack([(i * 137.508) % 360 / 2, np.full(len(i), 200), np.full(len(i), 240)], axis=1)
    rgb = cv2.cvtColor(hsv.astype(np.uint8)[None], cv2.COLOR_HSV2RGB)[0]
    return rgb


def image_corner_rays(model: str, params: list[float], width: int, height: int) -> np.ndarray:
    """Camera-frame directions [4 x 3] (z = 1) of the image corners (distorted pixels
    (0,0), (w,0), (w,h), (0,h)), through the camera model."""
    corners = np.array([[0, 0], [width, 0], [width, height], [0, height]], float)
    if model == "SIMPLE_DIVISION":
        f, cx, cy, k = params
        xu = Intrinsics(width, height, f, cx, cy, k).pixels_to_normalized(corners)
    else:
        import pycolmap

        cam = pycolmap.Camera(model=model, width=width, height=height, params=list(params))
        xu = np.asarray(cam.cam_from_img(corners), float)
    return np.column_stack([xu, np.ones(4)])


def frustum_mesh(poses: list[Pose], rays: list[np.ndarray], size: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Frusta as (vertices [5C x 3] world, faces [4C x 3], edges [8C x 2]); per camera the
    centre then the 4 corners at depth `size` along the optical axis."""
    verts, faces, edges = [], [], []
    for c, (pose, r) in enumerate(zip(poses, rays)):
        inv = pose.inverse()
        base = 5 * c
        verts.append(pose.centre[None])
        verts.append(inv.transform(r * size))
        for k in range(4):
            a, b = base + 1 + k, base + 1 + (k + 1) % 4
            faces.append([base, a, b])
            edges += [[base, a], [a, b]]
    return np.vstack(verts), np.array(faces), np.array(edges)


MODEL_FILES = ("cameras", "images", "points3D")
"""The files of a COLMAP model (each as .txt or .bin) an export needs."""


def _check_text_model_file(path: Path) -> None:
    """InputError when a COLMAP text file is cut short: its last line unterminated, or fewer
    (or more) data lines than its header's `# Number of ...: N` promises."""
    text = path.read_text()
    if text and not text.endswith("\n"):
        raise InputError(f"{path}: COLMAP model file is cut short (last line incomplete)")
    lines = text.splitlines()
    header = [ln for ln in lines if ln.startswith("#")]
    data = [ln for ln in lines if not ln.startswith("#")]
    count = next((ln.split(":", 1)[1].split(",")[0].strip() for ln in header if ln.startswith("# Number of ")), None)
    if count is None or not count.isdigit():
        return
    per_entry = 2 if any("two lines of data per" in ln for ln in header) else 1
    if len(data) != int(count) * per_entry:
        raise InputError(f"{path}: COLMAP model file is cut short ({len(data)} data lines, its header promises "
                         f"{int(count) * per_entry})")


def _check_sparse(sparse: Path) -> bool:
    """Whether sparse/ holds a COLMAP model; InputError when it holds part of one (a file of
    MODEL_FILES missing, or a text file of the model cut short)."""
    if not sparse.is_dir():
        return False
    present = {n for n in MODEL_FILES if (sparse / f"{n}.txt").is_file() or (sparse / f"{n}.bin").is_file()}
    if not present:
        return False
    missing = [f"{n}.txt" for n in MODEL_FILES if n not in present]
    if missing:
        raise InputError(f"{sparse}: incomplete COLMAP model (no {', '.join(missing)})")
    for path in sorted(sparse.glob("*.txt")):
        _check_text_model_file(path)
    return True


def _read_points(sparse: Path) -> pd.DataFrame:
    import pycolmap

    try:
        rec = pycolmap.Reconstruction(str(sparse))
    except Exception as exc:  # noqa: BLE001 - pycolmap raises its own types; re-raised with the folder
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise InputError(f"{sparse}: cannot read the COLMAP model ({first})") from None
    rows = [
        (pid, *p.xyz, *p.color, p.error, p.track.length())
        for pid, p in sorted(rec.points3D.items())
    ]
    cols = ["point3D_id", "x", "y", "z", "red", "green", "blue", "error", "track_length"]
    df = pd.DataFrame(rows, columns=cols)
    return df.astype({"point3D_id": "int64", "x": "float64", "y": "float64", "z": "float64", "red": "uint8",
                      "green": "uint8", "blue": "uint8", "error": "float64", "track_length": "int64"})


def _auto_size(centres: np.ndarray, points: np.ndarray) -> float:
    if len(centres) > 1:
        d = np.linalg.norm(centres[:, None] - centres[None], axis=2)
        base = np.median(d[np.triu_indices(len(centres), 1)])
        if base > 0:
            return float(0.2 * base)
    if len(points):
        d = np.linalg.norm(points - centres.mean(axis=0), axis=1)
        if np.median(d) > 0:
            return float(0.1 * np.median(d))
    return 1.0


def _export_points(sparse: Path, recon: Path, out: Path, written: list[Path]) -> pd.DataFrame:
    """points.ply, points.csv and colmap/ from the COLMAP model in sparse/; the points table."""
    points = _read_points(sparse)
    written.append(write_ply(
        out / "points.ply",
        {c: points[c].to_numpy() for c in ("x", "y", "z", "red", "green", "blue", "error")},
        comments=(f"webcam3d static points from {recon.name}",),
    ))
    points.to_csv(out / "points.csv", index=False)
    written.append(out / "points.csv")
    shutil.copytree(sparse, out / "colmap", dirs_exist_ok=True)
    written.append(out / "colmap")
    return points


def _export_cameras(cams_pq: Path, points: pd.DataFrame, out: Path, frustum_size: float | None,
                    written: list[Path]) -> None:
    """cameras.ply (frusta) and cameras.csv from cameras.parquet."""
    cams = read_table(cams_pq, CAMERAS).sort_values("camera").reset_index(drop=True)
    poses = [Pose.from_quat_wxyz(r[["qw", "qx", "qy", "qz"]].to_numpy(float), r[["tx", "ty", "tz"]].to_numpy(float))
             for _, r in cams.iterrows()]
    centres = np.array([p.centre for p in poses])
    rays = [image_corner_rays(r.model, list(r.params), int(r.width), int(r.height)) for _, r in cams.iterrows()]
    size = frustum_size or _auto_size(centres, points[["x", "y", "z"]].to_numpy(float))
    verts, faces, edges = frustum_mesh(poses, rays, size)
    colours = np.repeat(palette(np.arange(len(cams))), 5, axis=0)
    written.append(write_ply(
        out / "cameras.ply",
        {"x": verts[:, 0], "y": verts[:, 1], "z": verts[:, 2],
         "red": colours[:, 0], "green": colours[:, 1], "blue": colours[:, 2],
         "camera_index": np.repeat(np.arange(len(cams)), 5)},
        faces=faces, edges=edges,
        comments=(f"frusta of cameras {' '.join(cams.camera)}, depth {size:.4g}",),
    ))
    table = pd.DataFrame({"camera": cams.camera, "centre_x": centres[:, 0], "centre_y": centres[:, 1],
                          "centre_z": centres[:, 2]})
    for c in ("qw", "qx", "qy", "qz", "tx", "ty", "tz", "width", "height", "model", "alpha", "beta", "fps"):
        table[c] = cams[c]
    table["params"] = [" ".join(f"{v:.10g}" for v in p) for p in cams.params]
    table.to_csv(out / "cameras.csv", index=False)
    written.append(out / "cameras.csv")


def _export_trajectories(traj_pq: Path, out: Path, written: list[Path]) -> None:
    """trajectories.csv, .parquet and .ply from trajectories.parquet."""
    traj = read_table(traj_pq, TRAJECTORIES).sort_values(["object_id", "t"]).reset_index(drop=True)
    traj.to_csv(out / "trajectories.csv", index=False)
    written.append(out / "trajectories.csv")
    written.append(write_table(traj, out / "trajectories.parquet", TRAJECTORIES))
    rgb = palette(traj.object_id.to_numpy())
    written.append(write_ply(
        out / "trajectories.ply",
        {"x": traj.x.to_numpy(), "y": traj.y.to_numpy(), "z": traj.z.to_numpy(),
         "red": rgb[:, 0], "green": rgb[:, 1], "blue": rgb[:, 2],
         "object_id": traj.object_id.to_numpy(), "t": traj.t.to_numpy(float)},
        comments=("webcam3d object trajectories, t in s on the reference clock",),
    ))


def export(recon_dir: str | Path, out_dir: str | Path, frustum_size: float | None = None) -> list[Path]:
    """Export `recon_dir` into `out_dir` (see module docstring); returns the files written.

    Raises InputError when recon_dir has none of sparse/, cameras.parquet, trajectories.parquet,
    or when sparse/ holds an incomplete COLMAP model (checked before anything is written).
    out_dir must not be recon_dir (inputs are never overwritten).
    """
    recon, out = Path(recon_dir), Path(out_dir)
    if not recon.is_dir():
        raise InputError(f"{recon}: reconstruction directory does not exist")
    if out.resolve() == recon.resolve():
        raise InputError(f"{out}: export directory must differ from the reconstruction directory")
    sparse, cams_pq, traj_pq = recon / "sparse", recon / "cameras.parquet", recon / "trajectories.parquet"
    if not (sparse.is_dir() or cams_pq.is_file() or traj_pq.is_file()):
        raise InputError(f"{recon}: no sparse/, cameras.parquet or trajectories.parquet to export")
    has_model = _check_sparse(sparse)
    out.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    skipped: dict[str, str] = {}
    metrics = {}
    if (recon / "metrics.json").is_file():
        metrics = json.loads((recon / "metrics.json").read_text())

    points = pd.DataFrame(columns=["x", "y", "z"])
    if has_model:
        points = _export_points(sparse, recon, out, written)
    else:
        skipped["points"] = "no COLMAP model in sparse/"
    if cams_pq.is_file():
        _export_cameras(cams_pq, points, out, frustum_size, written)
    else:
        skipped["cameras"] = "no cameras.parquet"
    if traj_pq.is_file():
        _export_trajectories(traj_pq, out, written)
    else:
        skipped["trajectories"] = "no trajectories.parquet"

    (out / "README.txt").write_text(README)
    written.append(out / "README.txt")
    write_json({"source": str(recon), "status": metrics.get("status", "unknown"), "reason": metrics.get("reason", ""),
                "files": [p.name for p in written], "skipped": skipped}, out / "export.json")
    written.append(out / "export.json")
    log.info("exported %s to %s (%d files, skipped %s)", recon, out, len(written), skipped or "nothing")
    return written
