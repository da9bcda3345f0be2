"""Performance suite of the whole workflow (issue 8): wall time of the main job from scratch,
of a no-op rerun, and of a partial rebuild after one camera's tracker setting changes (which
jobs ran), against the decode-only time of all videos as the floor.

    benchmarks/run_all.sh                      # the main job: results/all_datasets
    benchmarks/run_all.sh --tiny               # a tiny two-camera dataset (seconds)
    benchmarks/run_all.sh --configfile my.yaml --target results/my_ds/report.html

Runs in a fresh working directory (default: a new temp dir; --workdir to choose) with its own
output cache, so "from scratch" computes everything. The change: the camera's `tracking:`
override when the workflow has a tracking rule (W3D_TRACKER_CHANGE, JSON, default
{"preset": "knn"}), else its `fps:` override (the per-camera setting of the frames rule).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import yaml

REPO = Path(__file__).resolve().parents[1]
_JOB = re.compile(r"^(?:local)?rule (\w+):\s*$", re.M)


def jobs_run(log: str) -> list[str]:
    out = []
    starts = list(_JOB.finditer(log))
    for i, m in enumerate(starts):
        block = log[m.end(): starts[i + 1].start() if i + 1 < len(starts) else len(log)]
        w = re.search(r"^\s+wildcards: (.*)$", block, re.M)
        out.append(f"{m.group(1)}[{w.group(1).strip()}]" if w else m.group(1))
    return out


def snakemake(wd: Path, configs: list[Path], target: str, cores: int) -> tuple[float, str, int]:
    cmd = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile"), "--directory", str(wd),
           "--workflow-profile", str(REPO / "workflow/profiles/default"), "--cores", str(cores)]
    for c in configs:
        cmd += ["--configfile", str(c)]
    env = dict(os.environ, SNAKEMAKE_OUTPUT_CACHE=str(wd / ".cache/snakemake"),
               PYTHONPATH=os.pathsep.join(filter(None, [str(REPO / "src"), os.environ.get("PYTHONPATH")])))
    t = time.perf_counter()
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    p = subprocess.run([*cmd, "--", target], capture_output=True, text=True, env=env, cwd=wd)
    dt = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    log = p.stdout + p.stderr
    if p.returncode:
        sys.exit(f"snakemake failed ({p.returncode}):\n{log[-4000:]}")
    return dt, log, cpu


def decode_floor(wd: Path) -> tuple[float, int, int]:
    """Seconds to decode every frame of every camera video the workflow read."""
    videos = set()
    for cj in wd.glob("results/*/cams/*/camera.json"):
        src = json.loads(cj.read_text()).get("source")
        if src and Path(src).suffix.lower() in (".mp4", ".avi", ".mkv", ".mov", ".webm"):
            videos.add(src if Path(src).is_absolute() else str(wd / src))
    t, n = time.perf_counter(), 0
    for v in sorted(videos):
        cap = cv2.VideoCapture(v)
        while cap.read()[0]:
            n += 1
        cap.release()
    return time.perf_counter() - t, len(videos), n


def tiny_dataset(wd: Path) -> Path:
    rng = np.random.default_rng(0)
    bg = rng.integers(0, 255, (120, 160, 3), dtype=np.uint8)
    lines = ["datasets:", "  tiny:", "    cameras:"]
    for i in range(2):
        path = wd / f"cam{i}.mp4"
        wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), 10.0, (160, 120))
        for j in range(60):
            img = bg.copy()
            cv2.rectangle(img, (10 + 2 * j + 5 * i, 55), (20 + 2 * j + 5 * i, 65), (0, 0, 255), -1)
            wr.write(img)
        wr.release()
        lines.append(f"      cam{i}: {{video: {path}}}")
    cfg = wd / "tiny.yaml"
    cfg.write_text("\n".join(lines) + "\n")
    return cfg


def change_one_camera(wd: Path, configs: list[Path]) -> tuple[Path, str] | None:
    """An extra config file that changes one setting of one camera, and its description."""
    merged: dict = {}
    for c in [REPO / "config/datasets.yaml", *configs]:
        merged.update((yaml.safe_load(c.read_text()) or {}).get("datasets", {}))
    has_tracking = any(re.search(r"^rule tracking\b", s.read_text(), re.M) for s in (REPO / "rules").glob("*.smk"))
    change = json.loads(os.environ.get("W3D_TRACKER_CHANGE", '{"preset": "knn"}'))
    for ds, e in merged.items():
        if e.get("cameras"):
            cam = sorted(e["cameras"])[-1]
            entry = dict(e["cameras"][cam])
            if has_tracking:
                entry["tracking"] = change
                what = f"datasets.{ds}.cameras.{cam}.tracking = {change}"
            else:
                entry["fps"] = 12.5
                what = f"datasets.{ds}.cameras.{cam}.fps = 12.5 (no tracking rule yet: the frames rule's per-camera setting)"
            out = wd / "change.yaml"
            out.write_text(yaml.safe_dump({"datasets": {ds: e | {"cameras": e["cameras"] | {cam: entry}}}}))
            return out, what
    for ds, e in merged.items():
        if e.get("twin") and has_tracking:
            out = wd / "change.yaml"
            out.write_text(yaml.safe_dump({"datasets": {ds: e | {"tracking": change}}}))
            return out, f"datasets.{ds}.tracking = {change} (twins have no per-camera entries)"
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--target", default="results/all_datasets")
    ap.add_argument("--configfile", type=Path, action="append", default=[])
    ap.add_argument("--workdir", type=Path)
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--tiny", action="store_true", help="a generated two-camera dataset instead of the nine twins")
    a = ap.parse_args()
    wd = (a.workdir or Path(tempfile.mkdtemp(prefix="webcam3d-bench-"))).resolve()
    wd.mkdir(parents=True, exist_ok=True)
    # the Snakefile's `configfile:` paths are relative to the working directory
    shutil.copytree(REPO / "config", wd / "config", dirs_exist_ok=True)
    configs = [c.resolve() for c in a.configfile]
    target = a.target
    if a.tiny:
        configs.append(tiny_dataset(wd))
        target = "results/tiny/report.html" if a.target == "results/all_datasets" else a.target
    rows = []
    dt, log, cpu = snakemake(wd, configs, target, a.cores)
    rows.append(("from scratch", dt, cpu, len(jobs_run(log)), ""))
    dt, log, cpu = snakemake(wd, configs, target, a.cores)
    rows.append(("no-op rerun", dt, cpu, len(jobs_run(log)), "nothing to be done" if "Nothing to be done" in log else "JOBS RAN"))
    ch = change_one_camera(wd, configs)
    if ch:
        dt, log, cpu = snakemake(wd, [*configs, ch[0]], target, a.cores)
        rows.append(("partial rebuild", dt, cpu, len(jobs_run(log)), ", ".join(jobs_run(log))))
        dt, log, cpu = snakemake(wd, configs, target, a.cores)
        fetched = len(re.findall(r"Symlinking output file \S+ from cache", log)) - len(re.findall(r"Moving output file \S+ to cache", log))
        rows.append(("changed back", dt, cpu, len(jobs_run(log)), f"{fetched} outputs restored from the cache; " + ", ".join(jobs_run(log))))
    floor, n_videos, n_frames = decode_floor(wd)
    print(f"# webcam3d run_all: target {target}, {a.cores} cores, workdir {wd}")
    print(f"# decode-only floor: {floor:.2f} s for {n_frames} frames of {n_videos} videos")
    if ch:
        print(f"# change: {ch[1]}")
    load = os.getloadavg()[0]
    print(f"# load average at the end: {load:.1f} on {os.cpu_count()} CPUs (wall times include contention; CPU = user+sys of snakemake and its jobs)")
    print("| step | wall (s) | CPU (s) | wall / decode floor | jobs run | notes |\n|---|---|---|---|---|---|")
    for name, dt, cpu, n, note in rows:
        ratio = f"{dt / floor:.1f}" if floor > 0 else "–"
        print(f"| {name} | {dt:.2f} | {cpu:.2f} | {ratio} | {n} | {note} |")
    noop = rows[1][1]
    print(f"# no-op rerun {'OK' if noop <= 5.0 else 'OVER'} (target <= 5 s): {noop:.2f} s wall, {rows[1][2]:.2f} s CPU")


if __name__ == "__main__":
    main()
