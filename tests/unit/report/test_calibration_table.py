"""Calibration table: rows per camera from the records, ground-truth errors."""

import numpy as np
import pytest

from webcam3d import io
from webcam3d.camera import Camera, Intrinsics, Pose
from webcam3d.report import calibration_table as tables


def test_rows_and_errors(tmp_path):
    g = {"cam0": Intrinsics.centred(1280, 720, 1000.0, -0.2), "cam1": Intrinsics.centred(1280, 720, 800.0, -0.1)}
    single = {"cam0": {"status": "ok", "f": 1050.0, "k": -0.22, "k_pix": -0.2 / 1000.0**2, "params": [1050.0, 640, 360, -0.22]},
              "cam1": {"status": "failed", "f": None, "k": None, "k_pix": None, "params": None}}
    two = {"cam0__cam1": {"status": "ok", "n_inliers": 100, "f_a": 990.0, "f_b": 808.0, "k_a": -0.2, "k_b": -0.1,
                          "k_pix_a": -0.2 / 1000.0**2, "k_pix_b": -0.1 / 800.0**2,
                          "params_a": [990.0, 640, 360, -0.2], "params_b": [808.0, 640, 360, -0.1]}}
    df = tables.calibration_rows("d", single, two, g)
    assert list(df["camera"]) == ["cam0", "cam1"]
    assert df.loc[0, "f_err_single_pct"] == pytest.approx(5.0) and df.loc[1, "f_err_two_pct"] == pytest.approx(1.0)
    assert df.loc[0, "ray_dist_single_deg"] == pytest.approx(0.0, abs=1e-9) and np.isnan(df.loc[1, "f_err_single_pct"])
    assert df.loc[1, "status_two"] == "ok" and df.loc[1, "pair_two"] == "cam0__cam1"
    # files in, file out
    for c, r in single.items():
        io.write_json(r, tmp_path / c / "calib_single.json")
    io.write_json(two["cam0__cam1"], tmp_path / "cam0__cam1" / "calib_two_view.json")
    gt = {c: io.camera_record(Camera(c, i, Pose()), 10.0, 0.0) for c, i in g.items()}
    io.write_json(gt, tmp_path / "gt" / "cameras.json")
    out = tables.main([tmp_path / c / "calib_single.json" for c in single], [tmp_path / "cam0__cam1" / "calib_two_view.json"],
                      tmp_path / "gt", "d", tmp_path / "calibration.csv")
    assert "f_err_two_pct" in out.read_text().splitlines()[0]


def test_write_all(tmp_path):
    import pandas as pd

    pd.DataFrame({"dataset": ["d"], "camera": ["c0"], "f_single": [1000.0], "f_two": [np.nan], "status_single": ["ok"],
                  "status_two": ["failed"]}).to_csv(tmp_path / "a.csv", index=False)
    csv, md = tables.write_all([tmp_path / "a.csv"], tmp_path / "all")
    assert "| d | c0 | 1000 |" in md.read_text() and len(pd.read_csv(csv)) == 1


def test_tracks_only_cameras_are_listed_without_images(tmp_path):
    from webcam3d.sources import NO_IMAGES

    single = {"cam0": {"status": "ok", "f": 800.0, "k": -0.1}}
    df = tables.calibration_rows("ds", single, {}, None, tracks_only=["cam1", "cam2"]).set_index("camera")
    assert list(df.index) == ["cam0", "cam1", "cam2"]
    assert (df.loc[["cam1", "cam2"], ["status_single", "status_two"]] == NO_IMAGES).all().all()
    assert df.loc["cam0", "status_single"] == "ok" and df.loc["cam0", "status_two"] == "missing"
