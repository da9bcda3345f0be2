"""Reports: numbers come from the workflow files, missing stages say "not run", pages are
self-contained and render in headless Chromium (Debian package `chromium`)."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from report_fixture import make_dataset_dir  # noqa: E402

from webcam3d.report import collect, dataset_report, gt_sync, summary_report, undistort_image  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
TABLES = ["dataset-table", "matching-table", "calibration-table", "sync-table", "reconstruction-table"]


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    root = tmp_path_factory.mktemp("site")
    full, gt = make_dataset_dir(root, "demo")
    bare, _ = make_dataset_dir(root, "bare", stages=())
    dataset_report(full, full / "report.html", gt_dir=gt)
    dataset_report(bare, bare / "report.html")
    summary_report([full, bare], root / "results/all_datasets/index.html", gt_dirs={"demo": str(gt)})
    return root, full, bare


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


def test_summary_links_and_status(site):
    root, _, _ = site
    h = (root / "results/all_datasets/index.html").read_text()
    assert 'href="../demo/report.html"' in h and 'href="../bare/report.html"' in h
    stages = h.split('id="stages-table"', 1)[1].split("</table>", 1)[0]
    assert stages.count("not run") >= 4  # bare: calibration, matching, sync, reconstruction
    assert "failed" in stages  # demo: one camera's single-view calibration failed


def test_gt_sync_convention():
    gt = {"a": {"fps": 25.0, "t0": 2.0}, "b": {"fps": 10.0, "t0": 0.5}}
    s = gt_sync(gt, "a")
    assert s["a"] == (0.04, 0.0) and s["b"] == (0.1, -1.5)


def test_undistort_image_straightens_lines():
    """A straight line imaged through the division model is curved; undistorting with the
    same k straightens it again (pinhole f, cx, cy unchanged)."""
    from webcam3d.camera import Intrinsics

    i = Intrinsics(320, 240, 200.0, 160.0, 120.0, -0.3)
    img = np.zeros((240, 320, 3), np.uint8)
    xs = np.linspace(-0.7, 0.7, 400)
    uv = i.normalized_to_pixels(np.column_stack([xs, np.full_like(xs, 0.45)]))
    for u, v in uv.astype(int):
        cv2.circle(img, (u, v), 1, (255, 255, 255), -1)
    und = undistort_image(img, i.f, i.cx, i.cy, i.k)
    rows = [np.nonzero(und[:, x, 0] > 128)[0].mean() for x in range(60, 260, 20) if (und[:, x, 0] > 128).any()]
    assert np.ptp(rows) < 3.0  # straight again
    rows_d = [np.nonzero(img[:, x, 0] > 128)[0].mean() for x in range(60, 260, 20)]
    assert np.ptp(rows_d) > 4.0  # and it was curved


def test_collect_without_any_file(tmp_path):
    c = collect(tmp_path)
    assert c["cameras"] == [] and c["recon_metrics"] is None
    dataset_report(tmp_path, tmp_path / "r.html")
    assert "not run" in (tmp_path / "r.html").read_text()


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


def test_sync_section_names_candidates_accepted_by_cycles(tmp_path):
    """A pair whose candidate the joint solve accepted shows the candidate's numbers and says so."""
    from webcam3d.io import read_json, write_json
    from webcam3d.report import sync_section

    d, gt = make_dataset_dir(tmp_path, "cyc", stages=("sync",))
    sj = next((d / "pairs").glob("*/sync.json"))
    rec = read_json(sj)
    write_json({"status": "failed", "reason": "ambiguous offset", "candidate": rec | {"status": "unreliable",
                                                                                   "beta_b": 1.2875}}, sj)
    pair = sj.parent.name
    html_ = sync_section(collect(d, gt))
    assert "accepted by cycle consistency" not in html_ and "1.288" not in html_
    write_json({"pairs_accepted_by_cycles": [pair], "cycle_tol_frames": 2.0,
                "candidates": {pair: {"accepted": True, "reason": "closes the triangles via cam9"}}}, d / "sync.json")
    html_ = sync_section(collect(d, gt))
    assert f"accepted by cycle consistency: {pair}" in html_ and "closes the triangles via cam9" in html_ and "1.288" in html_
