"""Reading a results/{ds}/ directory: an empty one is a report of stages not run."""

from __future__ import annotations

from webcam3d.report.collect import collect
from webcam3d.report.pages import dataset_report


def test_collect_without_any_file(tmp_path):
    c = collect(tmp_path)
    assert c["cameras"] == [] and c["recon_metrics"] is None
    dataset_report(tmp_path, tmp_path / "r.html")
    assert "not run" in (tmp_path / "r.html").read_text()
