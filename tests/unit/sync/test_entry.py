"""Tests of webcam3d.sync.entry: the file-level entries of a pair and a dataset."""

from __future__ import annotations

import pytest

from webcam3d.camera import fundamental_from_cameras

from .common import _check_accuracy, _two_view_record
from .synthetic_sync import two_cameras


def test_main_pair_and_dataset_files(tmp_path, data):
    from webcam3d import io, schemas
    from webcam3d.report.sync_figure import plot_pair
    from webcam3d.sync import PairInputs, main_dataset, main_pair

    ta, tb, fa, fb, truth = data
    paths = {}
    for cam, t, fps in (("cam0", ta, fa), ("cam1", tb, fb)):
        paths[cam] = (io.write_table(t, tmp_path / cam / "tracks.parquet", schemas.TRACKS),
                      io.write_json({"width": 1280, "height": 720, "fps": fps, "frames": 9000}, tmp_path / cam / "camera.json"))
    ca, cb = two_cameras()
    ver = io.write_json({"status": "ok", "F": fundamental_from_cameras(ca, cb), "frame": "distorted"}, tmp_path / "v.json")
    out = tmp_path / "pairs" / "cam0__cam1"
    inputs = PairInputs(paths["cam0"][0], paths["cam1"][0], paths["cam0"][1], paths["cam1"][1], verified=ver)
    rec, ta_px, tb_px = main_pair({"search_range_s": 130.0, "check_static": True}, inputs, out / "sync.json",
                                  names=("cam0", "cam1"))
    plot_pair(rec, ta_px, tb_px, out / "sync.png")  # as the rule script does after main_pair
    assert rec["status"] == "ok" and rec["F_source"] == "static"
    assert (out / "sync.png").stat().st_size > 1000
    assert io.read_json(out / "sync.json")["b"] == pytest.approx(rec["b"])
    ds = main_dataset([out / "sync.json"], {"cam0": paths["cam0"][1], "cam1": paths["cam1"][1]}, ["cam0", "cam1"],
                      tmp_path / "sync.json")
    c1 = ds["cameras"]["cam1"]
    # frame j of cam1 at t = alpha j + beta on cam0's clock: truth t0_b = -offset
    assert c1["alpha"] == pytest.approx(1 / fb, rel=1e-3)
    assert c1["beta"] == pytest.approx(-37.37, abs=0.5 / fb)


def test_main_pair_two_view_undistorts_distorted_tracks(tmp_path, data):
    """Strongly distorted tracks, calib_single failed, a two-view record (F + k_pix, focal
    unreliable): sync undistorts with its k's, uses its F and finds the offset."""
    from webcam3d import io, schemas
    from webcam3d.camera import Camera, Intrinsics, distort_normalized
    from webcam3d.sync import PairInputs, main_pair

    ta, tb, fa, fb, truth = data
    ca0, cb0 = two_cameras()
    ks = {"cam0": -0.45, "cam1": -0.3}
    cams = {c.name: Camera(c.name, Intrinsics.centred(1280, 720, c.intrinsics.f, k=ks[c.name]), c.pose) for c in (ca0, cb0)}
    paths = {}
    for cam, t, fps in (("cam0", ta, fa), ("cam1", tb, fb)):
        i = cams[cam].intrinsics
        xu = (t[["x", "y"]].to_numpy(float) - [i.cx, i.cy]) / i.f
        xd = distort_normalized(xu, i.k) * i.f + [i.cx, i.cy]  # the pinhole tracks, distorted
        td = t.assign(x=xd[:, 0], y=xd[:, 1]).dropna(subset=["x", "y"])
        paths[cam] = (io.write_table(td, tmp_path / cam / "tracks.parquet", schemas.TRACKS),
                      io.write_json({"width": 1280, "height": 720, "fps": fps, "frames": 9000}, tmp_path / cam / "camera.json"))
        io.write_json({"status": "failed", "reason": "no lines", "f": None, "k": None}, tmp_path / cam / "calib_single.json")
    two = io.write_json(_two_view_record(cams["cam0"], cams["cam1"]), tmp_path / "calib_two_view.json")
    out = tmp_path / "pairs" / "cam0__cam1"
    inputs = PairInputs(paths["cam0"][0], paths["cam1"][0], paths["cam0"][1], paths["cam1"][1],
                        calib_a=tmp_path / "cam0" / "calib_single.json", calib_b=tmp_path / "cam1" / "calib_single.json",
                        calib_two_view=two)
    rec, *_ = main_pair({"search_range_s": 130.0, "check_static": False}, inputs, out / "sync.json", names=("cam0", "cam1"))
    assert rec["undistortion_source"] == "calib_two_view" and rec["pixels"] == "undistorted"
    assert rec["F_source"] == "static"
    _check_accuracy(rec, truth)
    # switched off: raw distorted pixels, no static F
    inputs2 = PairInputs(paths["cam0"][0], paths["cam1"][0], paths["cam0"][1], paths["cam1"][1], calib_two_view=two,
                         use_two_view=False)
    rec2, *_ = main_pair({"search_range_s": 130.0, "check_static": False, "models": ["F"]}, inputs2, out / "sync2.json",
                         names=("cam0", "cam1"))
    assert rec2["undistortion_source"] == "none" and rec2["F_source"] == "trajectories"


def test_pair_without_images_is_synchronised_from_tracks_alone(tmp_path, data):
    """A pair with a camera that supplies only tracks: no static F or calibration is looked
    for (none exists), the record says why, and the tracks still synchronise."""
    from webcam3d import io, schemas
    from webcam3d.sync import PairInputs, main_pair

    ta, tb, fa, fb, _ = data
    paths = [(io.write_table(t, tmp_path / c / "tracks.parquet", schemas.TRACKS),
              io.write_json({"width": 1280, "height": 720, "fps": f, "frames": 9000}, tmp_path / c / "camera.json"))
             for c, t, f in (("cam0", ta, fa), ("t1", tb, fb))]
    inputs = PairInputs(paths[0][0], paths[1][0], paths[0][1], paths[1][1], tracks_only=("t1",))
    rec, _, _ = main_pair({"search_range_s": 130.0}, inputs, tmp_path / "sync.json", names=("cam0", "t1"))
    assert rec["static_F_note"].startswith("no images (tracks only): t1 supplies only tracks")
    assert rec["tracks_only"] == ["t1"] and rec["pixels"] == "distorted" and rec["status"] in ("ok", "unreliable")
