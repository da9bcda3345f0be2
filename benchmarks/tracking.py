"""Benchmark of per-camera tracking (issue 3), one command:

    PYTHONPATH=src python benchmarks/tracking.py [--twins-dir results/twins] [--only croatia ...]
                                                  [--preset mog2] [--set key=value ...]

For every twin in --twins-dir (videos <cam>.mp4, ground_truth/visibility.parquet and
cameras.json, as written by webcam3d.synth) and each camera: tracks matched to the
ground truth (webcam3d.evaluation.tracking; reference: the middle of each object's visible
extent, median_error_point_px: the error against the projected 3D reference point
instead): recall of objects visible >= 2 s, precision (points), track precision, median
centre error, identity switches per ground-truth track, frames/s achieved and its ratio to
the decode-only frame rate of the same video measured in the same run (all frames decoded once
without processing, plain BGR with FFmpeg's default threads, interleaved in chunks of 25 frames
while the tracker's worker threads are paused): fps_ratio (wall clock), cpu_ratio (process CPU
time per frame, all threads) and busiest_thread_ratio (decode-only CPU per frame over the
busiest tracker thread's CPU per frame: the best wall ratio on free cores, one per thread). Then
../shared/data/real/opencv_samples/vtest.avi: tracks drawn on the background (PNG) and the
count of tracks longer than 2 s. Tables go to stdout and to --out (Markdown + CSV).
Missing twins are listed, not faked: generate them with `snakemake --cores 2 results/all_datasets`.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "src"))

from webcam3d import io  # noqa: E402
from webcam3d.evaluation.tracking import TARGETS, EvalConf, evaluate, meets_targets  # noqa: E402
from webcam3d.report.tracks_figure import draw_tracks  # noqa: E402
from webcam3d.tracking import make_conf, track_video  # noqa: E402

TWINS = ["croatia", "newyork", "timesq", "aalshav", "branhot", "branpor", "rottpor", "texair", "lauwhav"]
VTEST = next(
    (p / "shared/data/real/opencv_samples/vtest.avi" for p in (REPO.parent, REPO.parent.parent) if (p / "shared").is_dir()),
    REPO.parent / "shared/data/real/opencv_samples/vtest.avi",
)


def _value(v: str):
    for t in (int, float):
        try:
            return t(v)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(v.lower(), v)


def load_config(extra: list[str]) -> dict:
    """The workflow's validated configuration (config.yaml + datasets.yaml + --configfile)."""
    import yaml

    from webcam3d import config as w3c

    cfg: dict = {}
    for f in [REPO / "config/config.yaml", REPO / "config/datasets.yaml", *map(Path, extra)]:
        cfg = w3c.deep_merge(cfg, yaml.safe_load(Path(f).read_text()) or {})
    cfg = w3c.validate(cfg, w3c.load_schema(REPO / "workflow/schemas/config.schema.yaml"))
    return cfg


def camera_conf(cfg: dict, ds: str, cam: str, overrides: dict) -> dict:
    """Tracker settings of one camera exactly as the workflow resolves them, plus overrides."""
    from webcam3d import config as w3c

    entry = cfg["datasets"].get(ds, {"twin": ds})
    cams = {cam: (entry.get("cameras") or {}).get(cam, {})}
    return w3c.stage_conf(cfg, {ds: entry | {"cameras": cams}}, ds, cam, "tracking") | overrides


def bench_twin(tdir: Path, cfg: dict, overrides: dict) -> list[dict]:
    gt_dir = tdir / "ground_truth"
    vis = pd.read_parquet(gt_dir / "visibility.parquet")
    cams = json.loads((gt_dir / "cameras.json").read_text())
    rows = []
    for cam in sorted(cams):
        video = tdir / f"{cam}.mp4"
        fps = float(cams[cam]["fps"])
        conf = camera_conf(cfg, tdir.name, cam, overrides)
        tracks, info = track_video(video, conf, progress=False, fps=fps)
        m = evaluate(tracks, vis[vis.camera == cam], fps)
        # the same tracks against the projected 3D reference point (ships: the waterline)
        m_point = evaluate(tracks, vis[vis.camera == cam], fps, EvalConf(reference="point"))
        row = {"twin": tdir.name, "camera": cam, "status": info["status"]} | m
        row["median_error_point_px"] = m_point["median_error_px"]
        row["idsw_fragment_swap_dup"] = f"{m['id_switches_fragment']}/{m['id_switches_swap']}/{m['id_switches_duplicate']}"
        row |= {k: info.get(k, float("nan")) for k in ("fps", "decode_fps", "fps_ratio", "cpu_ratio", "busiest_thread_ratio",
                                                      "threads", "probe_decode_threads", "frames_processed")}
        row["width"], row["height"] = cams[cam]["width"], cams[cam]["height"]
        row["reason"] = info.get("reason", "")
        row["conf"] = json.dumps({k: v for k, v in conf.items() if k != "decode_probe_frames"})
        rows.append(row)
        print(f"  {tdir.name}/{cam}: {m['n_recalled']}/{m['n_gt_evaluated']} recalled, "
              f"precision {m['precision']:.3f}, error {m['median_error_px']:.2f} px, "
              f"{info.get('fps', float('nan')):.0f} frames/s (ratio {info.get('fps_ratio', float('nan')):.2f})",
              flush=True)
    return rows


def bench_vtest(conf: dict, out: Path) -> dict:
    if not VTEST.is_file():
        return {"status": "skipped", "reason": f"{VTEST} absent"}
    tracks, info = track_video(VTEST, conf, progress=False)
    bg = info.pop("background", None)
    io.write_image(draw_tracks(bg, tracks), out / "vtest_tracks.png")
    fps = info.get("video_fps", 10.0)
    dur = tracks.groupby("track_id").frame.agg(lambda f: f.max() - f.min() + 1) / fps if len(tracks) else pd.Series(dtype=float)
    return {
        "status": info["status"],
        "frames": info["frames_processed"],
        "tracks": int(len(dur)),
        "tracks_over_2s": int((dur >= 2.0).sum()),
        "fps": info.get("fps"),
        "decode_fps": info.get("decode_fps"),
        "fps_ratio": info.get("fps_ratio"),
        "cpu_ratio": info.get("cpu_ratio"),
        "busiest_thread_ratio": info.get("busiest_thread_ratio"),
        "threads": info.get("threads"),
        "png": str(out / "vtest_tracks.png"),
    }


COLS = ["twin", "camera", "width", "height", "n_gt_evaluated", "recall", "precision", "precision_on_object", "track_precision",
        "median_error_px", "median_error_point_px", "id_switches_per_gt", "idsw_fragment_swap_dup", "fps", "decode_fps", "fps_ratio", "cpu_ratio", "busiest_thread_ratio", "threads", "pass"]


def markdown(df: pd.DataFrame, cols: list[str] = COLS) -> str:
    head = "| " + " | ".join(cols) + " |\n|" + "---|" * len(cols) + "\n"
    lines = []
    for _, r in df.iterrows():
        cells = []
        for c in cols:
            v = r[c]
            if isinstance(v, float):
                cells.append("nan" if not np.isfinite(v) else (f"{v:.0f}" if c in ("fps", "decode_fps") else f"{v:.3g}"))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return head + "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--twins-dir", type=Path, default=REPO / "results/twins")
    ap.add_argument("--only", nargs="*", default=None, help="twin names (default all nine)")
    ap.add_argument("--preset", default=None, help="override every camera's preset")
    ap.add_argument("--configfile", nargs="*", default=[], help="extra workflow config files")
    ap.add_argument("--set", nargs="*", default=[], metavar="KEY=VALUE", help="TrackerConf overrides")
    ap.add_argument("--out", type=Path, default=REPO / "results/benchmarks/tracking")
    ap.add_argument("--no-vtest", action="store_true")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    overrides = {"decode_probe_frames": 10**9} | ({"preset": args.preset} if args.preset else {})
    overrides |= {k: _value(v) for k, v in (s.split("=", 1) for s in args.set)}
    make_conf(overrides)  # fail early on a bad option
    cfg = load_config(args.configfile)
    conf = camera_conf(cfg, "vtest", "cam0", overrides)
    args.out.mkdir(parents=True, exist_ok=True)
    print(f"tracking benchmark: workflow config per camera, overrides {overrides}, {os.cpu_count()} CPUs, "
          f"load {os.getloadavg()[0]:.1f}", flush=True)
    rows, missing = [], []
    for name in args.only or TWINS:
        tdir = args.twins_dir / name
        if not (tdir / "ground_truth" / "visibility.parquet").is_file():
            missing.append(name)
            continue
        rows += bench_twin(tdir, cfg, overrides)
    if rows:
        df = pd.DataFrame(rows)
        # throughput is judged on the CPU ratio (process CPU time per frame, tracking vs
        # decode-only): on a shared machine the wall-clock ratio measures the scheduler
        df["pass"] = [
            ",".join(k for k, ok in meets_targets(r | {"fps_ratio": r["cpu_ratio"]}).items() if not ok) or "all"
            for r in df.to_dict("records")
        ]
        df["pass"] = df["pass"].map(lambda s: "yes" if s == "all" else "miss: " + s)
        df.to_csv(args.out / "twins.csv", index=False)
        md = markdown(df)
        (args.out / "twins.md").write_text(md)
        print("\nTargets: " + ", ".join(f"{k} {'<=' if k == 'median_error_px' else '<' if k == 'id_switches_per_gt' else '>='} {v}" for k, v in TARGETS.items())
              + " (throughput judged on cpu_ratio; idsw_fragment_swap_dup: identity switches by kind)")
        print(md)
    if missing:
        print(f"twins not found in {args.twins_dir}: {', '.join(missing)} "
              "(generate them: snakemake --cores 2 results/all_datasets)")
    if not args.no_vtest:
        v = bench_vtest(conf, args.out)
        (args.out / "vtest.json").write_text(json.dumps(v, indent=2, default=float) + "\n")
        print(f"vtest.avi: {v}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
