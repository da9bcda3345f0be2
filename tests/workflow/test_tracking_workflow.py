"""Workflow test of the tracking rule: outputs per camera, and changing one camera's tracker
in config reruns only that camera's tracking (Snakemake dry-run job list and --summary)."""
from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile")]


def _smk(workdir: Path, *args: str) -> str:
    proc = subprocess.run([*SNAKEMAKE, "--directory", str(workdir), *args], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, f"snakemake failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc.stdout + proc.stderr


def _config(tmp_path: Path, videos, cam1_tracking: str = ", tracking: {threads: 2}") -> Path:
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(
        "datasets:\n  tiny:\n    cameras:\n"
        f"      cam0: {{video: {videos[0]}}}\n"
        f"      cam1: {{video: {videos[1]}{cam1_tracking}}}\n"
        "    tracking: {min_duration_s: 0.5, warmup_frames: 20, decode_probe_frames: 0}\n"
    )
    return cfg


def _jobs(dry_run: str) -> list[tuple[str, str]]:
    """(rule, camera) of the jobs a dry run would execute."""
    jobs = []
    for block in re.split(r"\n(?=(?:local)?rule )", dry_run):
        m = re.match(r"(?:local)?rule (\w+):", block.strip())
        if m:
            c = re.search(r"wildcards: .*cam=([A-Za-z0-9-]+)", block)
            jobs.append((m.group(1), c.group(1) if c else ""))
    return sorted(jobs)


def _tracking_jobs(dry_run: str) -> list[str]:
    return [cam for rule, cam in _jobs(dry_run) if rule == "tracking"]


def test_tracking_rule_and_per_camera_rerun(tmp_path, tiny_videos):
    targets = [f"results/tiny/cams/{c}/{f}" for c in ("cam0", "cam1") for f in ("tracks.parquet", "frames.parquet")]
    cfg = _config(tmp_path, tiny_videos)
    _smk(tmp_path, "--cores", "2", *targets, "--configfile", str(cfg))
    for cam in ("cam0", "cam1"):
        d = tmp_path / "results/tiny/cams" / cam
        info = json.loads((d / "tracks.json").read_text())
        assert info["status"] == "ok", info
        assert info["conf"]["min_duration_s"] == 0.5  # dataset override reached the tracker
        # cam1's threads setting reserves 2 cores for its rule, which the script passes on
        assert info["threads"] == (2 if cam == "cam1" else 1) and info["segment_ahead"] == (cam == "cam1")
        assert len(pd.read_parquet(d / "tracks.parquet")) > 10
        assert (d / "tracks.png").is_file()
        assert "frames/s" in (tmp_path / f"logs/tiny/tracking/{cam}.log").read_text()
    assert _tracking_jobs(_smk(tmp_path, "-n", *targets, "--configfile", str(cfg))) == []
    # the tracks do not depend on the thread count: changing it reruns nothing
    cfg = _config(tmp_path, tiny_videos, cam1_tracking=", tracking: {threads: 1}")
    assert _tracking_jobs(_smk(tmp_path, "-n", *targets, "--configfile", str(cfg))) == []
    # switch cam1 to CSRT: only cam1's tracking is out of date (not its frames, not cam0)
    cfg = _config(tmp_path, tiny_videos, cam1_tracking=", tracking: {preset: csrt}")
    assert _jobs(_smk(tmp_path, "-n", *targets, "--configfile", str(cfg))) == [("tracking", "cam1")]
    summary = _smk(tmp_path, "--summary", *targets, "--configfile", str(cfg))
    rows = {ln.split("\t")[0]: ln for ln in summary.splitlines() if "tracks.parquet" in ln}
    assert "params" in rows["results/tiny/cams/cam1/tracks.parquet"].lower()
    assert "params" not in rows["results/tiny/cams/cam0/tracks.parquet"].lower()
