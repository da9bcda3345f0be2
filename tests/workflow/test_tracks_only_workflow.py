"""Workflow test: cameras that supply only tracks have no images, so no stage that needs pixels
is scheduled for them (frames, single-view calibration, static matching and what rests on
it), while the video pairs of a mixed dataset are still matched; the tables that summarise
those stages list them as "no images (tracks only)"."""
from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest

from tests.workflow.test_workflow import run_snakemake

IMAGE_RULES = {"frames", "calib_single", "match_pair", "verify_pair", "calib_two_view"}


def _tracks(path: Path) -> str:
    path.write_text("frame,x,y,track_id\n" + "".join(f"{j},{100 + j},{80 + j},1\n" for j in range(50)))
    return str(path)


def _config(tmp_path: Path, videos) -> Path:
    t = [_tracks(tmp_path / f"t{i}.csv") for i in range(3)]
    cfg = tmp_path / "tracks_only.yaml"
    cfg.write_text(
        "datasets:\n"
        "  tonly:\n    cameras:\n"
        f"      t0: {{tracks: {t[0]}, width: 3840, height: 2160, fps: 30}}\n"
        f"      t1: {{tracks: {t[1]}, width: 1920, height: 1080, fps: 25}}\n"
        f"      t2: {{tracks: {t[2]}, width: 1920, height: 1080, fps: 25}}\n"
        "  mixed:\n    cameras:\n"
        f"      cam0: {{video: {videos[0]}}}\n      cam1: {{video: {videos[1]}}}\n"
        f"      t0: {{tracks: {t[0]}, width: 3840, height: 2160, fps: 30}}\n"
    )
    return cfg


def _planned(log: str) -> dict[str, set[tuple[str, ...]]]:
    """{rule: {wildcard values}} of every job a dry run plans."""
    out: dict[str, set[tuple[str, ...]]] = {}
    for block in re.split(r"\n(?=(?:local)?rule \w+:)", log):
        m = re.match(r"(?:local)?rule (\w+):", block.strip())
        if not m:
            continue
        w = re.search(r"^\s+wildcards: (.*)$", block, re.M)
        out.setdefault(m.group(1), set()).add(tuple(sorted(p.strip() for p in w.group(1).split(","))) if w else ())
    return out


def test_dry_run_schedules_no_image_stage_for_tracks_only_cameras(tmp_path, tiny_videos):
    cfg = _config(tmp_path, tiny_videos)
    targets = [f"results/{ds}/{f}" for ds in ("tonly", "mixed") for f in ("report.html", "calibration.csv", "matching.parquet")]
    proc = run_snakemake(tmp_path, "-n", *targets, "--configfile", str(cfg))
    jobs = _planned(proc.stdout + proc.stderr)
    image_jobs = {(r, w) for r in IMAGE_RULES for w in jobs.get(r, ())}
    assert not {j for j in image_jobs if "ds=tonly" in j[1]}, image_jobs
    assert not {j for j in image_jobs if "cam=t0" in j[1] or any("t0" in v and "pair" in v for v in j[1])}, image_jobs
    # the mixed dataset still samples, calibrates and matches its two videos
    assert jobs["frames"] == {("cam=cam0", "ds=mixed"), ("cam=cam1", "ds=mixed")}
    assert jobs["calib_single"] == {("cam=cam0", "ds=mixed"), ("cam=cam1", "ds=mixed")}
    assert jobs["match_pair"] == {("ds=mixed", "matcher=sift", "pair=cam0__cam1"), ("ds=mixed", "matcher=learned", "pair=cam0__cam1")}
    assert jobs["calib_two_view"] == {("ds=mixed", "pair=cam0__cam1")}
    # every camera still has its facts, tracks and every pair its synchronisation
    assert len(jobs["camera"]) == len(jobs["tracking"]) == 6 and len(jobs["sync_pair"]) == 6


@pytest.mark.slow
def test_tables_say_no_images_for_tracks_only_cameras(tmp_path, tiny_videos):
    """The matching and calibration tables of the mixed dataset: the video pair matched, the
    pairs with the tracks-only camera and that camera itself "no images (tracks only)"."""
    cfg = _config(tmp_path, tiny_videos)
    run_snakemake(tmp_path, "--cores", "2", "results/mixed/matching.parquet", "results/mixed/calibration.csv",
                  "results/tonly/calibration.csv", "results/tonly/matching.parquet", "--configfile", str(cfg))
    match = pd.read_parquet(tmp_path / "results/mixed/matching.parquet")
    assert set(match[match.pair == "cam0__cam1"].status) <= {"ok", "unreliable", "failed"}
    assert set(match[match.pair != "cam0__cam1"].status) == {"no images (tracks only)"}
    assert len(match) == 3 * 4
    calib = pd.read_csv(tmp_path / "results/mixed/calibration.csv").set_index("camera")
    assert calib.loc["t0", "status_single"] == calib.loc["t0", "status_two"] == "no images (tracks only)"
    assert calib.loc["cam0", "status_single"] != "no images (tracks only)"
    only = pd.read_csv(tmp_path / "results/tonly/calibration.csv")
    assert set(only.status_single) == set(only.status_two) == {"no images (tracks only)"}
    assert set(pd.read_parquet(tmp_path / "results/tonly/matching.parquet").status) == {"no images (tracks only)"}
    assert sorted(p.parent.name for p in (tmp_path / "results").rglob("background.png")) == ["cam0", "cam1"]
