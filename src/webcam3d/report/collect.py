"""Reading one results/{ds}/ directory for the report: every file a page shows, as one dict.

Files read (those that exist), relative to results/{ds}/:
    dataset.json, cams/{cam}/camera.json, cams/{cam}/background.png,
    cams/{cam}/calib_single.json, pairs/{a}__{b}/*.json (calib_two_view.json, sync.json, ...),
    pairs/{a}__{b}/*.parquet (match tables), variants/*/metrics.json,
    reconstruction/{metrics.json, cameras.parquet, trajectories.parquet, sparse/},
    any other *.png figure under results/{ds}/ (embedded with its path as caption),
    and the ground truth directory (cameras.json, objects.parquet) when known.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from webcam3d.evaluation.ground_truth import gt_cameras

def json_or_none(path: Path) -> dict | None:
    """The JSON record at path; None when the file is missing or not JSON."""
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return None


def calib_fk(rec: dict) -> tuple[float | None, float | None]:
    """(f, k) from a calibration record, whatever the key layout (f/k, focal, params)."""
    if not rec:
        return None, None
    f = rec.get("f", rec.get("focal"))
    k = rec.get("k", rec.get("distortion"))
    if f is None and isinstance(rec.get("params"), list) and len(rec["params"]) >= 4:
        f, k = rec["params"][0], rec["params"][3]
    if f is None and isinstance(rec.get("intrinsics"), dict):
        return calib_fk(rec["intrinsics"])
    return (f if isinstance(f, (int, float)) else None), (k if isinstance(k, (int, float)) else None)


def collect(ds_dir: str | Path, gt_dir: str | Path | None = None) -> dict:
    """Everything the report shows, read from the files of one results/{ds}/ directory."""
    d = Path(ds_dir)
    info = json_or_none(d / "dataset.json") or {}
    cams = info.get("cameras") or sorted(p.name for p in (d / "cams").glob("*") if p.is_dir())
    pairs = info.get("pairs") or sorted(p.name for p in (d / "pairs").glob("*__*") if p.is_dir())
    if gt_dir is None and info.get("ground_truth"):
        gt_dir = info["ground_truth"]
    gt = gt_cameras(Path(gt_dir)) if gt_dir else {}
    out: dict[str, Any] = {"dir": d, "name": info.get("dataset", d.name), "info": info, "cameras": cams,
                           "pairs": pairs, "gt_dir": str(gt_dir) if gt_dir else None, "gt": gt}
    out["camera_info"] = {c: json_or_none(d / "cams" / c / "camera.json") for c in cams}
    out["calib_single"] = {c: json_or_none(d / "cams" / c / "calib_single.json") for c in cams}
    out["pair_json"] = {p: {f.stem: json_or_none(f) for f in sorted((d / "pairs" / p).glob("*.json"))} for p in pairs}
    out["pair_tables"] = {}
    for p in pairs:
        tabs = {}
        for f in sorted((d / "pairs" / p).glob("*.parquet")):
            try:
                tabs[f.stem] = pd.read_parquet(f)
            except Exception:  # noqa: BLE001 - shown as unreadable
                tabs[f.stem] = None
        out["pair_tables"][p] = tabs
    out["variants"] = {v.name: json_or_none(v / "metrics.json") for v in sorted((d / "variants").glob("*")) if v.is_dir()}
    rd = d / "reconstruction"
    out["recon_metrics"] = json_or_none(rd / "metrics.json") if rd.is_dir() else None
    out["recon_cameras"] = pd.read_parquet(rd / "cameras.parquet") if (rd / "cameras.parquet").is_file() else None
    out["recon_traj"] = pd.read_parquet(rd / "trajectories.parquet") if (rd / "trajectories.parquet").is_file() else None
    out["recon_points"] = _sparse_points(rd / "sparse")
    out["gt_objects"] = None
    if gt_dir and (Path(gt_dir) / "objects.parquet").is_file():
        out["gt_objects"] = pd.read_parquet(Path(gt_dir) / "objects.parquet")
    out["figures"] = sorted(p for p in d.rglob("*.png") if p.name != "background.png" and "sparse" not in p.parts)
    return out


def _sparse_points(sparse: Path) -> np.ndarray | None:
    """[N x 6] xyz rgb from a COLMAP text model's points3D.txt (no pycolmap needed)."""
    f = sparse / "points3D.txt"
    if not f.is_file():
        return None
    rows = []
    for line in f.read_text().splitlines():
        if line.startswith("#") or not line.strip():
            continue
        v = line.split()
        rows.append([float(x) for x in v[1:7]])
    return np.array(rows).reshape(-1, 6)


def stat(v: Any, key: str = "mean") -> float | None:
    """A number from a metrics entry that is either a number or {mean, median, n}."""
    if isinstance(v, dict):
        v = v.get(key)
    return v if isinstance(v, (int, float)) else None


def overall_error(m: dict, name: str, key: str) -> float | None:
    """Overall e_cp/e_traj of a metrics record: its `all` entry, else the mean over cameras."""
    v = m.get(name)
    if not isinstance(v, dict):
        return stat(v)
    if "all" in v:
        return stat(v["all"], key)
    vals = [x for x in (stat(x, key) for x in v.values()) if x is not None]
    return float(np.mean(vals)) if vals else None
