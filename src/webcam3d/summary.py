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
        # webcam3d.synth's manifest: kinds, objects (count), objects_seen_by_all (count)
        rec["object_kinds"] = manifest.get("kinds")
        rec["objects"] = manifest.get("objects")
        rec["objects_in_both"] = manifest.get("objects_seen_by_all", manifest.get("objects_in_both"))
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


def write_matching_table(matching_parquets: list[str | Path], out_dir: str | Path) -> Path:
    """results/all_datasets/matching.{csv,md}: paper Table 2 layout, tentative and verified
    matches per matcher and estimator, one row per dataset and pair, with the status."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    frames = []
    for p in matching_parquets:
        df = pd.read_parquet(p)
        df.insert(0, "dataset", Path(p).parent.name)
        frames.append(df)
    df = pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=["dataset", "pair"])
    df.to_csv(out / "matching.csv", index=False)
    if len(df):
        wide = df.pivot_table(index=["dataset", "pair"], columns=["matcher", "estimator"], values="verified", aggfunc="first")
        tent = df.groupby(["dataset", "pair", "matcher"])["tentative"].first().unstack("matcher")
        table = pd.DataFrame(index=wide.index)
        for m in ("sift", "learned"):
            if m in tent:
                table[f"{m} tentative"] = tent[m]
            for e in ("ransac", "magsac"):
                if (m, e) in wide:
                    st = df[(df.matcher == m) & (df.estimator == e)].set_index(["dataset", "pair"])["status"]
                    table[f"{m} {e} verified"] = [f"{v} ({st.get(i, '?')})" for i, v in zip(wide.index, wide[(m, e)])]
        table = table.reset_index()
    else:
        table = df
    (out / "matching.md").write_text("# Matching (tentative / verified, status)\n\n" + to_markdown(table))
    return out / "matching.md"
