"""Reading a dataset's ground truth (ground_truth/cameras.json) for the comparisons and the
report: the raw camera records, the true intrinsics, the true focal and distortion of one
record and the synchronisation the records imply."""

from __future__ import annotations

from pathlib import Path

from webcam3d import io
from webcam3d.camera import Intrinsics


def gt_cameras(gt_dir: Path | None) -> dict[str, dict]:
    """{camera: record} of gt_dir/cameras.json; {} when there is none or it is unreadable."""
    if gt_dir is None:
        return {}
    try:
        recs = io.read_json(Path(gt_dir) / "cameras.json")
    except io.InputError:
        return {}
    return recs or {}


def gt_intrinsics(gt_dir: str | Path | None) -> dict[str, Intrinsics] | None:
    """{camera: true Intrinsics} of gt_dir/cameras.json; None when there is no such file."""
    if not (gt_dir and (Path(gt_dir) / "cameras.json").is_file()):
        return None
    return {name: cam.intrinsics for name, (cam, _fps, _t0) in io.read_gt_cameras(gt_dir).items()}


def gt_focal_k(rec: dict) -> tuple[float | None, float | None]:
    """(f, k) of one cameras.json record (params f, cx, cy, k); (None, None) without params."""
    return (rec["params"][0], rec["params"][3]) if rec.get("params") and len(rec["params"]) >= 4 else (None, None)


def gt_sync(gt: dict[str, dict], reference: str | None) -> dict[str, tuple[float, float]]:
    """Ground-truth (alpha, beta) per camera on the reference clock: frame j of camera i is at
    world time t0_i + j/fps_i, the reference clock is world time - t0_ref."""
    if not gt or reference not in gt:
        return {}
    t0r = gt[reference].get("t0", 0.0)
    return {c: (1.0 / r["fps"], r.get("t0", 0.0) - t0r) for c, r in gt.items() if r.get("fps")}
