"""The dataset report page: numbers come from the workflow files, missing stages say "not
run", pages are self-contained and render in headless Chromium (Debian package `chromium`)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[3]
TABLES = ["dataset-table", "matching-table", "calibration-table", "sync-table", "reconstruction-table"]


def text(path: Path) -> str:
    return re.sub(r"<[^>]+>", " ", path.read_text())


def test_page_has_every_table_and_no_external_resource(site):
    _, full, bare = site
    for page in (full / "report.html", bare / "report.html"):
        h = page.read_text()
        for tid in TABLES:
            assert f'id="{tid}"' in h
        assert 'id="view3d"' in h
        # self-contained: no link, script or image is fetched from anywhere
        assert not re.search(r'(src|href)="(https?:)?//', h)
        assert "<link" not in h


def test_numbers_come_from_files(site):
    _, full, _ = site
    t = text(full / "report.html")
    assert "525.0" in t and "5" in t  # cam0 single-view f (1.05 x 500) and its 5 % error vs GT
    assert "no lines found" in t  # failed stage shows status and reason
    assert "1.25" in t and "0.05" in t  # GT offset from cameras.json t0, estimate error 1.3 - 1.25
    m = (full / "report.html").read_text().split('id="matching-table"', 1)[1].split("</table>", 1)[0]
    assert "120" in m and "60" in m and "50" in m  # tentative, verified, inlier % from matching.parquet
    assert "too few inliers" in m  # the failed matcher's reason
    assert "100" in m  # exact projections: all verified matches agree with the GT fundamental matrix
    r = (full / "report.html").read_text().split('id="reconstruction-table"', 1)[1].split("</table>", 1)[0]
    assert "0.95" in r and "1.7" in r and "0.7" in r and "0.31" in r  # e_cp all mean, e_traj median, GT errors


def test_missing_stages_say_not_run(site):
    _, _, bare = site
    h = (bare / "report.html").read_text()
    for tid in ("matching-table", "calibration-table", "sync-table", "reconstruction-table"):
        table = h.split(f'id="{tid}"', 1)[1].split("</table>", 1)[0]
        assert "not run" in table, tid


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def chromium(*args: str, timeout: int = 90) -> subprocess.CompletedProcess:
    prof = tempfile.mkdtemp(prefix="chromium-")
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--enable-logging=stderr", "--v=0", f"--user-data-dir={prof}", *args]
    try:
        return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
    finally:
        shutil.rmtree(prof, ignore_errors=True)


@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (apt-get install -y chromium)")
def test_pages_render_in_headless_chromium(site, tmp_path):
    root, full, bare = site
    docs = REPO / "docs" if os.environ.get("WEBCAM3D_DOCS_SCREENSHOTS") else None
    for page, shot, tables in ((full / "report.html", "report_dataset.png", TABLES),
                               (bare / "report.html", "report_dataset_not_run.png", TABLES),
                               (root / "results/all_datasets/index.html", "report_index.png", ["datasets-table", "stages-table"])):
        dom = chromium("--dump-dom", page.as_uri())
        assert dom.returncode == 0, dom.stderr[-2000:]
        for tid in tables:
            assert f'id="{tid}"' in dom.stdout, (page, tid)
        assert "Uncaught" not in dom.stderr, dom.stderr[-2000:]
        if "view3d" in page.read_text():
            drawn = re.search(r'id="view3d"[^>]*data-drawn="([^"]+)"', dom.stdout)
            assert drawn, "the 3D view's script ran"
            if page == full / "report.html":
                assert drawn.group(1) == "2 cameras, 60 points, 2 trajectories"
        png = tmp_path / shot
        res = chromium(f"--screenshot={png}", "--window-size=1400,2400", page.as_uri())
        assert res.returncode == 0 and png.is_file(), res.stderr[-2000:]
        img = cv2.imread(str(png))
        assert img.shape[:2] == (2400, 1400)
        assert len(np.unique(img.reshape(-1, 3) // 16, axis=0)) > 20, "the page rendered content"
        if docs is not None:
            docs.mkdir(exist_ok=True)
            shutil.copy(png, docs / shot)
