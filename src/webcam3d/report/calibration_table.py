"""Per-dataset calibration table (paper Tables 4 and 5 layout, plus ground-truth columns):
one row per camera with the single-view and two-view focal length and distortion, their
status, and errors against ground truth when it exists. Every number comes from the
calib_single.json / calib_two_view.json records."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from webcam3d import io
from webcam3d.camera import Intrinsics
from webcam3d.evaluation.calibration import calibration_errors
from webcam3d.evaluation.ground_truth import gt_intrinsics
from webcam3d.sources import NO_IMAGES, no_images_reason


def _two_view_for(cam: str, two: dict[str, dict]) -> dict | None:
    """The best two-view record in which `cam` takes part (ok before unreliable, most inliers)."""
    rank = {"ok": 0, "unreliable": 1, "failed": 2}
    cands = []
    for pair, rec in two.items():
        a, b = pair.split("__")
        if cam not in (a, b):
            continue
        side = "a" if cam == a else "b"
        cands.append((rank.get(rec.get("status"), 3), -int(rec.get("n_inliers") or 0), pair, side, rec))
    if not cands:
        return None
    _, _, pair, side, rec = min(cands)
    return {"pair": pair, "status": rec.get("status"), "reason": rec.get("reason"), "f": rec.get(f"f_{side}"),
            "k": rec.get(f"k_{side}"), "k_pix": rec.get(f"k_pix_{side}"), "params": rec.get(f"params_{side}"),
            "method": rec.get(f"focal_method_{side}")}


def _num(x) -> float:
    return float(x) if x is not None else float("nan")


def calibration_rows(ds: str, single: dict[str, dict], two: dict[str, dict], gt: dict[str, Intrinsics] | None = None,
                     tracks_only: list[str] = ()) -> pd.DataFrame:
    """single: {camera: calib_single record}; two: {pair: calib_two_view record};
    gt: {camera: true Intrinsics} (optional); tracks_only: cameras without images (no
    calibration from images: status NO_IMAGES, single and two view). One row per camera."""
    rows = []
    for cam in sorted(set(single) | set(tracks_only)):
        if cam in tracks_only:
            s, t = {"status": NO_IMAGES, "reason": no_images_reason([cam], "to calibrate from")}, {"status": NO_IMAGES}
        else:
            s, t = single[cam], _two_view_for(cam, two) or {}
        row = {
            "dataset": ds, "camera": cam,
            "f_single": _num(s.get("f")), "k_single": _num(s.get("k")), "status_single": s.get("status"),
            "f_two": _num(t.get("f")), "k_two": _num(t.get("k")), "status_two": t.get("status", "missing"),
            "pair_two": t.get("pair"), "method_two": t.get("method"),
        }
        g = (gt or {}).get(cam)
        if g is not None:
            row |= calibration_errors(g, s, t)
        rows.append(row)
    return pd.DataFrame(rows)


def main(single_jsons: list[str | Path], two_jsons: list[str | Path], gt_dir: str | Path | None, ds: str, output: str | Path,
         tracks_only: list[str] = ()) -> Path:
    """results/{ds}/calibration.csv from the dataset's calibration records; tracks_only: its
    cameras without images (rows with status NO_IMAGES)."""
    single = {Path(p).parent.name: io.read_json(p) for p in single_jsons}
    two = {Path(p).parent.name: io.read_json(p) for p in two_jsons}
    df = calibration_rows(ds, single, two, gt_intrinsics(gt_dir), list(tracks_only))
    Path(output).parent.mkdir(parents=True, exist_ok=True)
    df.to_csv(output, index=False)
    return Path(output)


def write_all(calibration_csvs: list[str | Path], out_dir: str | Path) -> tuple[Path, Path]:
    """Concatenate per-dataset calibration.csv files into out_dir/calibration.csv and a
    Markdown table (focal lengths and distortions side by side, paper Tables 4 and 5 plus
    ground truth) out_dir/calibration.md. For the all_datasets rule."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    frames = [pd.read_csv(p) for p in calibration_csvs]
    df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()
    df.to_csv(out / "calibration.csv", index=False)
    cols = [c for c in ("dataset", "camera", "f_single", "f_two", "f_gt", "f_err_single_pct", "f_err_two_pct",
                        "k_single", "k_two", "k_gt", "ray_dist_single_deg", "ray_dist_two_deg",
                        "status_single", "status_two") if c in df.columns]

    def cell(v):
        if isinstance(v, float):
            return "" if not np.isfinite(v) else (f"{v:.0f}" if abs(v) >= 100 else f"{v:.3g}")
        return "" if v is None else str(v)

    lines = ["# Calibration (single view, two views, ground truth)", "",
             "| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in df[cols].itertuples(index=False)]
    (out / "calibration.md").write_text("\n".join(lines) + "\n")
    return out / "calibration.csv", out / "calibration.md"
