"""Workflow test of the matching stage: tiny pair with no overlap -> valid empty results."""
from __future__ import annotations

import json

import pandas as pd
import pytest

from tests.workflow.test_workflow import run_snakemake, tiny_config
from tests.conftest import write_moving_square_video


@pytest.mark.slow
def test_no_overlap_pair_gives_valid_failed_records(tmp_path):
    videos = [write_moving_square_video(tmp_path / f"cam{i}.mp4", seed=i) for i in range(2)]  # unrelated textures
    cfg = tiny_config(tmp_path, videos)
    run_snakemake(tmp_path, "--cores", "2", "results/tiny/matching.parquet", "--configfile", str(cfg))
    pair = tmp_path / "results/tiny/pairs/cam0__cam1"
    for matcher in ("sift", "learned"):
        assert pd.read_parquet(pair / f"matches_{matcher}.parquet").columns[:5].tolist() == ["xa", "ya", "xb", "yb", "score"]
        for est in ("ransac", "magsac"):
            rec = json.loads((pair / f"verified_{matcher}_{est}.json").read_text())
            assert rec["status"] in ("failed", "unreliable") and rec["reason"]
            assert (pair / f"verified_{matcher}_{est}.png").is_file()
    table = pd.read_parquet(tmp_path / "results/tiny/matching.parquet")
    assert len(table) == 4 and set(table["status"]) <= {"failed", "unreliable"}
