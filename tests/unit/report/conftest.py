import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))  # recon_fixture.py
sys.path.insert(0, str(Path(__file__).parent))  # report_fixture.py

from report_fixture import make_dataset_dir  # noqa: E402

from webcam3d.report.pages import dataset_report  # noqa: E402
from webcam3d.report.summary_page import summary_report  # noqa: E402


@pytest.fixture(scope="package")
def site(tmp_path_factory):
    """A full and a bare dataset with their report pages and the index of both."""
    root = tmp_path_factory.mktemp("site")
    full, gt = make_dataset_dir(root, "demo")
    bare, _ = make_dataset_dir(root, "bare", stages=())
    dataset_report(full, full / "report.html", gt_dir=gt)
    dataset_report(bare, bare / "report.html")
    summary_report([full, bare], root / "results/all_datasets/index.html", gt_dirs={"demo": str(gt)})
    return root, full, bare
