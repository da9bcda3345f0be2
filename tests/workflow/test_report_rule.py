"""Rule `report` on a tiny dataset through the real stages that exist, and `snakemake --report`."""

from __future__ import annotations

import sys
import zipfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from smk import snakemake  # noqa: E402


@pytest.mark.slow
def test_report_rule_and_snakemake_report(tmp_path, tiny_videos):
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text("datasets:\n  tiny:\n    cameras:\n" + "".join(f"      cam{i}: {{video: {v}}}\n" for i, v in enumerate(tiny_videos)))
    wd = tmp_path / "wd"
    wd.mkdir()
    snakemake(wd, "--cores", "2", "--configfile", str(cfg), "--", "results/tiny/report.html", timeout=900)
    h = (wd / "results/tiny/report.html").read_text()
    for tid in ("dataset-table", "matching-table", "calibration-table", "sync-table", "reconstruction-table", "view3d"):
        assert f'id="{tid}"' in h
    if (wd / "results/tiny/matching.parquet").is_file():
        assert "matching.parquet" in h and "GT Sampson" in h
    snakemake(wd, "--cores", "1", "--configfile", str(cfg), "--report", str(wd / "report.zip"), "--",
              "results/tiny/report.html")
    names = zipfile.ZipFile(wd / "report.zip").namelist()
    raw = [n for n in names if n.startswith("report/data/raw/")]
    assert any(n.endswith("/report.html") for n in raw), names  # the dataset report is in the Snakemake report
    assert any(n.endswith(".png") for n in raw), names  # with the stage figures declared through report()
