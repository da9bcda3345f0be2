"""Calibration stage entry points: files in, files out, status records, match fallback."""

import cv2
import numpy as np
import pandas as pd
import pytest

from scenes import corner_camera, render_corner
from webcam3d import io, schemas
from webcam3d.calib import stage
from webcam3d.camera import Camera, Intrinsics, Pose


def _pair(n=300, seed=0):
    rng = np.random.default_rng(seed)
    a = Camera("a", Intrinsics.centred(1280, 720, 900.0, -0.25), Pose.look_at([0, -20, 5], [0, 0, 0]))
    b = Camera("b", Intrinsics.centred(1280, 720, 1100.0, -0.1), Pose.look_at([15, -12, 8], [3, 0, -3]))  # well posed for focals from F
    X = rng.uniform([-8, -8, -2], [8, 8, 6], (4 * n, 3))
    ua, ub = a.project(X)[0], b.project(X)[0]
    m = a.in_image(ua) & b.in_image(ub)
    return ua[m][:n], ub[m][:n]


def _write_matches(path, ua, ub):
    df = pd.DataFrame({"xa": ua[:, 0], "ya": ua[:, 1], "xb": ub[:, 0], "yb": ub[:, 1], "score": np.ones(len(ua))})
    io.write_table(df, path, schemas.MATCHES)


def test_main_single(tmp_path):
    cam = corner_camera(640, 480, f=420.0, k=-0.2)
    img = cv2.cvtColor(render_corner(cam), cv2.COLOR_GRAY2BGR)
    io.write_image(img, tmp_path / "cam0/background.png")
    io.write_json({"width": 640, "height": 480, "fps": 10.0}, tmp_path / "cam0/camera.json")
    out = stage.main_single({"seed": 0}, tmp_path / "cam0/background.png", tmp_path / "cam0/camera.json",
                            tmp_path / "cam0/calib_single.json", tmp_path / "cam0/calib_single.png")
    rec = io.read_json(out)
    assert rec["status"] == "ok" and rec["params"][0] == pytest.approx(420.0, rel=0.02)
    assert io.read_image(tmp_path / "cam0/calib_single.png").shape == (480, 1280, 3)
    io.write_json({"width": 320, "height": 480}, tmp_path / "cam0/camera.json")
    with pytest.raises(io.InputError):
        stage.main_single({}, tmp_path / "cam0/background.png", tmp_path / "cam0/camera.json", tmp_path / "x.json")


def test_main_two_view_verified_and_fallback(tmp_path):
    ua, ub = _pair()
    for c in ("a", "b"):
        io.write_json({"camera": c, "width": 1280, "height": 720, "fps": 10.0}, tmp_path / f"{c}.json")
    _write_matches(tmp_path / "verified.parquet", ua, ub)
    io.write_json({"status": "ok"}, tmp_path / "verified.json")
    out = stage.main_two_view({"two_view": {"threshold_px": 1.0}}, tmp_path / "verified.parquet", tmp_path / "verified.json",
                              None, tmp_path / "a.json", tmp_path / "b.json", tmp_path / "calib.json")
    rec = io.read_json(out)
    assert rec["status"] == "ok" and rec["matches_source"] == "verified"
    assert rec["params_a"] == pytest.approx([900.0, 640.0, 360.0, -0.25], rel=1e-5)
    # verification failed -> tentative matches with 40 % outliers, own prefilter + RANSAC
    rng = np.random.default_rng(1)
    ub2 = ub.copy()
    bad = rng.random(len(ub)) < 0.4
    ub2[bad] = rng.uniform([0, 0], [1280, 720], (bad.sum(), 2))
    _write_matches(tmp_path / "tentative.parquet", ua, ub2)
    _write_matches(tmp_path / "verified.parquet", ua[:5], ub[:5])
    io.write_json({"status": "failed", "reason": "too few"}, tmp_path / "verified.json")
    rec = io.read_json(stage.main_two_view({}, tmp_path / "verified.parquet", tmp_path / "verified.json",
                                           tmp_path / "tentative.parquet", tmp_path / "a.json", tmp_path / "b.json",
                                           tmp_path / "calib2.json"))
    assert rec["matches_source"] == "tentative" and "own prefilter" in rec["reason"]
    assert rec["status"] == "ok" and rec["f_a"] == pytest.approx(900.0, rel=1e-3)


def test_main_two_view_too_few(tmp_path):
    ua, ub = _pair(10)
    for c in ("a", "b"):
        io.write_json({"width": 1280, "height": 720}, tmp_path / f"{c}.json")
    _write_matches(tmp_path / "v.parquet", ua, ub)
    rec = io.read_json(stage.main_two_view({}, tmp_path / "v.parquet", None, None, tmp_path / "a.json",
                                           tmp_path / "b.json", tmp_path / "c.json"))
    assert rec["status"] == "failed" and rec["params_a"] is None


def test_conf_errors():
    with pytest.raises(ValueError, match="unknown keys"):
        stage.two_view_conf({"two_view": {"nope": 1}})
    assert stage.single_conf({"seed": 3}).seed == 3


def test_main_two_view_anchor(tmp_path):
    from scenes import webcam_pair

    ua, ub = webcam_pair(0)
    io.write_json({"width": 1920, "height": 1080}, tmp_path / "a.json")
    io.write_json({"width": 1280, "height": 720}, tmp_path / "b.json")
    _write_matches(tmp_path / "v.parquet", ua, ub)
    io.write_json({"status": "ok", "f": 1500.0, "f_std": 15.0}, tmp_path / "sa.json")
    io.write_json({"status": "failed", "f": None}, tmp_path / "sb.json")
    rec = io.read_json(stage.main_two_view({}, tmp_path / "v.parquet", None, None, tmp_path / "a.json", tmp_path / "b.json",
                                           tmp_path / "c.json", calib_single_a=tmp_path / "sa.json",
                                           calib_single_b=tmp_path / "sb.json"))
    assert rec["status"] == "ok" and rec["focal_source"].startswith("f_a from single view")
    assert rec["f_b"] == pytest.approx(1000.0, rel=0.03)
    assert (rec["focal_method_a"], rec["focal_method_b"]) == ("single_view", "from_F_given_other")
    assert rec["pure"]["status"] in ("unreliable", "failed")


def test_single_lam_for_anchors_and_lines(tmp_path):
    # status ok: used as anchor distortion and as line distortion; a failed focal with enough
    # straight arcs: line distortion only; too few straight arcs: neither
    io.write_json({"status": "ok", "lam": -0.1, "n_arcs_straight": 20}, tmp_path / "ok.json")
    io.write_json({"status": "failed", "lam": -0.2, "n_arcs_straight": 12, "conf": {"min_arcs": 8}}, tmp_path / "novp.json")
    io.write_json({"status": "failed", "lam": -0.3, "n_arcs_straight": 5, "conf": {"min_arcs": 8}}, tmp_path / "few.json")
    assert stage._single_lam(tmp_path / "ok.json") == -0.1 and stage._single_lam(tmp_path / "ok.json", require_ok=False) == -0.1
    assert stage._single_lam(tmp_path / "novp.json") is None and stage._single_lam(tmp_path / "novp.json", require_ok=False) == -0.2
    assert stage._single_lam(tmp_path / "few.json", require_ok=False) is None
    assert stage._single_lam(None) is None
