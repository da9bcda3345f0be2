"""Workflow test of the calibration stage: two static room-corner videos -> calib_single.json,
calib_two_view.json (valid records with status), undistorted PNGs, calibration.csv."""
from __future__ import annotations

import json
import sys
from pathlib import Path

import cv2
import pytest

from tests.workflow.test_workflow import run_snakemake, tiny_config

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "unit" / "calib"))
from scenes import corner_camera, render_corner  # noqa: E402


def _video(path: Path, centre, n=12, fps=10.0) -> Path:
    img = cv2.cvtColor(render_corner(corner_camera(480, 360, f=320.0, k=-0.2, centre=centre)), cv2.COLOR_GRAY2BGR)
    wr = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (480, 360))
    for _ in range(n):
        wr.write(img)
    wr.release()
    return path


@pytest.mark.slow
def test_calibration_rules(tmp_path):
    videos = [_video(tmp_path / "cam0.mp4", (5.0, 4.0, 1.6)), _video(tmp_path / "cam1.mp4", (4.0, 5.5, 1.9))]
    cfg = tiny_config(tmp_path, videos, extra="calibration: {matcher: sift}\n")
    run_snakemake(tmp_path, "--cores", "2", "results/tiny/calibration.csv", "--configfile", str(cfg))
    for cam in ("cam0", "cam1"):
        rec = json.loads((tmp_path / f"results/tiny/cams/{cam}/calib_single.json").read_text())
        assert rec["status"] in ("ok", "unreliable", "failed") and rec["reason"]
        assert (tmp_path / f"results/tiny/cams/{cam}/calib_single.png").is_file()
    rec = json.loads((tmp_path / "results/tiny/pairs/cam0__cam1/calib_two_view.json").read_text())
    assert rec["status"] in ("ok", "unreliable", "failed") and "matches:" in rec["reason"]
    assert (tmp_path / "results/tiny/pairs/cam0__cam1/undistorted_two_view_b.png").is_file()
    assert (tmp_path / "results/tiny/calibration.csv").read_text().startswith("dataset,camera,f_single")
