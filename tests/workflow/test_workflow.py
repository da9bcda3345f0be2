"""Workflow tests: the DAG on tiny data, no-op reruns, bad config stops before any job."""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SNAKEMAKE = [sys.executable, "-m", "snakemake", "-s", str(REPO / "Snakefile")]


def run_snakemake(workdir: Path, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    proc = subprocess.run([*SNAKEMAKE, "--directory", str(workdir), *args], capture_output=True, text=True, timeout=600)
    if check and proc.returncode != 0:
        raise AssertionError(f"snakemake failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc


def tiny_config(tmp_path: Path, videos, extra: str = "") -> Path:
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text(
        "datasets:\n  tiny:\n    cameras:\n"
        + "".join(f"      cam{i}: {{video: {v}}}\n" for i, v in enumerate(videos))
        + extra
    )
    return cfg


def test_tiny_dataset_builds_and_reruns_nothing(tmp_path, tiny_videos):
    cfg = tiny_config(tmp_path, tiny_videos)
    targets = ("results/tiny/dataset.json", "results/tiny/cams/cam1/background.png")
    run_snakemake(tmp_path, "--cores", "2", *targets, "--configfile", str(cfg))
    rec = json.loads((tmp_path / "results/tiny/dataset.json").read_text())
    assert rec["cameras"] == ["cam0", "cam1"] and rec["fps"]["cam0"] == 10.0
    assert (tmp_path / "results/tiny/cams/cam1/background.png").is_file()
    again = run_snakemake(tmp_path, "--cores", "2", *targets, "--configfile", str(cfg))
    assert "Nothing to be done" in again.stdout + again.stderr


@pytest.mark.parametrize(
    "cams, expect",
    [
        ("      cam0: {vidoe: x.mp4}\n      cam1: {video: y.mp4}\n", "unknown key datasets.bad.cameras.cam0.vidoe"),
        ("      cam0: {video: /no/such.mp4}\n      cam1: {video: /no/such.mp4}\n", "datasets.bad.cameras.cam0.video"),
        ("      cam0: {video: x.mp4, fps: fast}\n      cam1: {video: y.mp4}\n", "datasets.bad.cameras.cam0.fps"),
    ],
)
def test_bad_config_stops_before_any_job(tmp_path, cams, expect):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("datasets:\n  bad:\n    cameras:\n" + cams)
    proc = run_snakemake(tmp_path, "-n", "--configfile", str(cfg), check=False)
    assert proc.returncode != 0
    lines = [ln for ln in (proc.stdout + proc.stderr).splitlines() if ln.strip()]
    assert len(lines) == 1 and expect in lines[0], lines


def test_lint_is_clean(tmp_path):
    proc = run_snakemake(REPO, "--lint", check=False)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]


def test_snakefmt_is_clean():
    proc = subprocess.run(
        [sys.executable, "-m", "snakefmt", "--check", "Snakefile", "rules"], cwd=REPO, capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
