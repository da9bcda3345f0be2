"""Dataset summaries: one record per dataset and the all-datasets tables (CSV + Markdown),
the analogue of the paper's Table 1. Every number comes from a workflow file."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from webcam3d.io import read_json, write_json
from webcam3d.evaluation.ground_truth import gt_cameras, gt_sync
from webcam3d.evaluation.sync import camera_sync_errors
from webcam3d.report.collect import overall_error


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


# Acceptance targets for the recommended variant of a dataset with ground truth.
RECON_TARGETS = {"rotation error (deg)": 0.5, "translation dir. error (deg)": 2.0, "focal error (%)": 3.0,
                 "e_cp mean (px)": 2.0, "e_traj median (px)": 1.0, "trajectory 3D error (% of distance)": 1.0}


def reconstruction_row(ds: str, variant: str, m: dict) -> dict:
    """One row of the reconstruction table (paper Table 3 layout plus ground-truth errors)."""
    g = m.get("ground_truth") or {}
    cams = (g.get("cameras") or {}).values()
    sync_frames = [c["sync_error_frames"] for c in cams if c.get("sync_error_frames") is not None]
    rec = m.get("reconstruction") or {}
    return {
        "dataset": ds, "variant": variant, "status": m.get("status"), "reason": m.get("reason", ""),
        "registered": f"{len(m.get('registered') or [])}/{m.get('n_cameras', '?')}",
        "static points": rec.get("static_points"), "splines": rec.get("splines"),
        "e_cp mean (px)": overall_error(m, "e_cp", "mean"), "e_traj median (px)": overall_error(m, "e_traj", "median"),
        "rotation error (deg)": g.get("rotation_error_deg"),
        "translation dir. error (deg)": g.get("translation_direction_error_deg"),
        "focal error (%)": g.get("focal_error_pct"),
        "sync error (frames)": max(sync_frames) if sync_frames else None,
        "trajectory 3D error (% of distance)": g.get("trajectory_3d_error_pct"),
        "seconds": m.get("seconds"),
    }


def recon_verdict(row: dict, rows_of_dataset: list[dict]) -> str:
    """'met' when the recommended variant meets every target of RECON_TARGETS (and SD_sc's e_traj is
    at most SO's for the same init/estimator), else the list of misses; 'failed: reason' when it
    is not ok; '' for an ok reconstruction without ground truth."""
    if row["status"] != "ok":
        return f"{row['status']}: {row['reason']}"
    if row["rotation error (deg)"] is None:
        return ""
    miss = [f"{k} {row[k]:.3g} > {t:g}" if row[k] is not None else f"{k} not measured"
            for k, t in RECON_TARGETS.items() if row[k] is None or row[k] > t]
    by = {r["variant"]: r for r in rows_of_dataset}
    for v, r in by.items():
        if v.endswith("-SD_sc") and r["status"] == "ok":
            so = by.get(v[: -len("SD_sc")] + "SO")
            if so and so["status"] == "ok" and None not in (r["e_traj median (px)"], so["e_traj median (px)"]) \
                    and r["e_traj median (px)"] > so["e_traj median (px)"]:
                miss.append(f"{v} e_traj > SO's")
    return "met" if not miss else "; ".join(miss)


def write_reconstruction_table(ds_dirs: list[str | Path], out_dir: str | Path) -> Path:
    """results/all_datasets/reconstruction.{csv,md}: every variant of every dataset
    (variants/*/metrics.json) and, per dataset, the recommended one with its verdict."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows, best = [], []
    for d in map(Path, ds_dirs):
        mine = [reconstruction_row(d.name, v.name, read_json(v / "metrics.json"))
                for v in sorted((d / "variants").glob("*")) if (v / "metrics.json").is_file()]
        rows += mine
        rec = d / "reconstruction" / "metrics.json"
        if rec.is_file():
            m = read_json(rec)
            r = reconstruction_row(d.name, m.get("recommended") or m.get("variant") or "?", m)
            best.append({**r, "verdict": recon_verdict(r, mine)})
    cols = list(reconstruction_row("", "", {}))
    table = pd.DataFrame(rows, columns=cols)
    table.to_csv(out / "reconstruction.csv", index=False)
    rec_table = pd.DataFrame(best, columns=[*cols, "verdict"])
    rec_table.to_csv(out / "reconstruction_recommended.csv", index=False)
    met = int((rec_table["verdict"] == "met").sum())
    with_gt = int((rec_table["verdict"] != "").sum())  # ok without ground truth has no verdict
    (out / "reconstruction.md").write_text(
        "# Reconstruction\n\n## Recommended variant per dataset\n\n"
        f"Targets: {', '.join(f'{k} <= {v:g}' for k, v in RECON_TARGETS.items())}; "
        f"met on {met} of {with_gt} datasets judged (failed or with ground truth).\n\n"
        + to_markdown(rec_table.round(3)) + "\n## Every variant\n\n" + to_markdown(table.round(3)))
    return out / "reconstruction.md"


def sync_row(ds: str, sync: dict, gt: dict[str, tuple[float, float]], fps: dict[str, float]) -> list[dict]:
    """Per non-reference camera of one dataset: the estimated alpha, beta and, with ground
    truth, the beta error in frames of the faster camera and the alpha error (%)."""
    rows = []
    ref = sync.get("reference")
    for cam, c in (sync.get("cameras") or {}).items():
        if cam == ref:
            continue
        row = {"dataset": ds, "camera": cam, "status": c.get("status"), "reason": c.get("reason", ""),
               "alpha (s/frame)": c.get("alpha"), "beta (s)": c.get("beta"),
               "beta error (frames)": None, "alpha error (%)": None}
        if cam in gt and c.get("alpha") is not None:
            row["beta error (frames)"], row["alpha error (%)"] = camera_sync_errors(c, gt[cam], fps)
        rows.append(row)
    return rows


def write_sync_table(ds_dirs: list[str | Path], out_dir: str | Path, gt_dirs: dict | None = None) -> Path:
    """results/all_datasets/sync.{csv,md}: each dataset's sync.json per camera, against ground truth."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for d in map(Path, ds_dirs):
        if not (d / "sync.json").is_file():
            continue
        sync = read_json(d / "sync.json")
        gt = gt_cameras(Path(gt_dirs[d.name])) if gt_dirs and gt_dirs.get(d.name) else {}
        fps = {c: v.get("fps") for c, v in (sync.get("cameras") or {}).items() if v.get("fps")}
        rows += sync_row(d.name, sync, gt_sync(gt, sync.get("reference")) if gt else {}, fps)
    cols = ["dataset", "camera", "status", "reason", "alpha (s/frame)", "beta (s)", "beta error (frames)", "alpha error (%)"]
    table = pd.DataFrame(rows, columns=cols)
    table.to_csv(out / "sync.csv", index=False)
    (out / "sync.md").write_text("# Synchronisation (per camera, to the reference clock)\n\n"
                                 "Targets: beta error <= 0.25 frame of the faster camera, alpha error <= 0.1 %.\n\n"
                                 + to_markdown(table.round(4)))
    return out / "sync.md"
