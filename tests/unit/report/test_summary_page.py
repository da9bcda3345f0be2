"""The index of all datasets: links to each report and the status of each stage."""

from __future__ import annotations


def test_summary_links_and_status(site):
    root, _, _ = site
    h = (root / "results/all_datasets/index.html").read_text()
    assert 'href="../demo/report.html"' in h and 'href="../bare/report.html"' in h
    stages = h.split('id="stages-table"', 1)[1].split("</table>", 1)[0]
    assert stages.count("not run") >= 4  # bare: calibration, matching, sync, reconstruction
    assert "failed" in stages  # demo: one camera's single-view calibration failed
