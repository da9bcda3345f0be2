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


def test_a_video_that_stops_decoding_fails_its_job_in_one_line(tmp_path, tiny_videos):
    """The container lists 40 frames (the check before the first job passes), the file holds 6:
    the frames job ends with one line naming the file, on the console and in its log."""
    import cv2
    import numpy as np

    full = tmp_path / "full.avi"
    w = cv2.VideoWriter(str(full), cv2.VideoWriter_fourcc(*"MJPG"), 10, (160, 120))
    rng = np.random.default_rng(0)
    for _ in range(40):
        w.write(rng.integers(0, 255, (120, 160, 3), dtype=np.uint8))
    w.release()
    cut = tmp_path / "cut.avi"
    cut.write_bytes(full.read_bytes()[: full.stat().st_size // 6])
    cfg = tmp_path / "cut.yaml"
    cfg.write_text(f"datasets:\n  cut:\n    cameras:\n      cam0: {{video: {cut}}}\n      cam1: {{video: {tiny_videos[1]}}}\n")
    proc = run_snakemake(tmp_path, "--cores", "1", "--configfile", str(cfg), "--", "results/cut/cams/cam0/background.png",
                         check=False)
    out = proc.stdout + proc.stderr
    assert proc.returncode != 0 and "Traceback" not in out
    line = [ln for ln in out.splitlines() if ln.startswith("webcam3d: ")]
    assert len(line) == 1 and f"{cut}: only " in line[0] and "sampled frames could be decoded" in line[0], out[-2000:]
    assert "sampled frames could be decoded" in (tmp_path / "logs/cut/frames/cam0.log").read_text()
