"""Dataset summaries: one record per dataset and the all-datasets tables (CSV + Markdown),
the analogue of the paper's Table 1. Every number comes from a workflow file."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from webcam3d.io import read_json, write_json


def dataset_record(ds: str, entry: dict, camera_infos: dict[str, dict], manifest: dict | None) -> dict:
    """Facts of one dataset from its cameras' camera.json and, for twins, the manifest."""
    cams = sorted(camera_infos)
    rec = {
        "dataset": ds,
        "twin": entry.get("twin"),
        "cameras": cams,
        "pairs": entry["pairs"],
        "reference": entry["reference"],
        "resolution": {c: [camera_infos[c]["width"], camera_infos[c]["height"]] for c in cams},
        "fps": {c: camera_infos[c]["fps"] for c in cams},
        "frames": {c: camera_infos[c]["frames"] for c in cams},
        "duration": {c: camera_infos[c]["duration"] for c in cams},
        "ground_truth": entry.get("ground_truth"),
        "control_points": entry.get("control_points"),
    }
    if manifest:
        rec["object_kinds"] = manifest.get("object_kinds")
        rec["objects"] = manifest.get("n_objects")
        rec["objects_in_both"] = manifest.get("n_objects_in_both")
    return rec


def datasets_table(records: list[dict]) -> pd.DataFrame:
    rows = []
    for r in records:
        cams = r["cameras"]
        rows.append(
            {
                "dataset": r["dataset"],
                "cameras": len(cams),
                "resolution": ", ".join(f"{w}x{h}" for w, h in (r["resolution"][c] for c in cams)),
                "fps": ", ".join(f"{r['fps'][c]:g}" for c in cams),
                "object kinds": ", ".join(r.get("object_kinds") or []) or "unknown",
                "objects": r.get("objects"),
                "objects in view (all cameras)": r.get("objects_in_both"),
                "duration (s)": round(max(r["duration"].values()), 1),
            }
        )
    return pd.DataFrame(rows)


def to_markdown(df: pd.DataFrame) -> str:
    def cell(v):
        return "" if v is None or (isinstance(v, float) and pd.isna(v)) else str(v)

    head = "| " + " | ".join(df.columns) + " |"
    sep = "|" + "|".join("---" for _ in df.columns) + "|"
    body = ["| " + " | ".join(cell(v) for v in row) + " |" for row in df.itertuples(index=False)]
    return "\n".join([head, sep, *body]) + "\n"


def write_all_datasets(dataset_json: list[str | Path], out_dir: str | Path) -> Path:
    """results/all_datasets: datasets.csv and datasets.md (Table 1 analogue)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    records = [read_json(p) for p in dataset_json]
    table = datasets_table(records)
    table.to_csv(out / "datasets.csv", index=False)
    (out / "datasets.md").write_text("# Datasets\n\n" + to_markdown(table))
    write_json({"datasets": [r["dataset"] for r in records]}, out / "index.json")
    return out
