"""Single-view calibration: arcs -> division parameter, vanishing points -> focal length."""

import numpy as np
import pytest

from scenes import corner_line_arcs
from webcam3d.calib import single_view as sv
from webcam3d.camera import Intrinsics, ray_angle_error_deg


def test_exact_arcs(cam):
    arcs = corner_line_arcs(cam)
    rec = sv.calibrate_from_arcs(arcs, 640, 480)
    assert rec["status"] == "ok", rec["reason"]
    assert rec["f"] == pytest.approx(420.0, rel=1e-6)
    assert rec["k"] == pytest.approx(-0.2, rel=1e-6)
    assert rec["params"] == pytest.approx([420.0, 320.0, 240.0, -0.2], rel=1e-6)
    assert rec["manhattan"]["third"] is not None and rec["n_vps"] == 3

def test_noisy_arcs(cam):
    rec = sv.calibrate_from_arcs(corner_line_arcs(cam, noise=0.5, seed=1), 640, 480)
    assert rec["status"] == "ok", rec["reason"]
    assert rec["f"] == pytest.approx(420.0, rel=0.02)
    est = Intrinsics.centred(640, 480, 420.0, rec["k_pix"] * 420.0**2)
    assert ray_angle_error_deg(est, cam.intrinsics) < 0.2

def test_image_end_to_end(cam, image):
    rec = sv.calibrate_single_view(image)
    assert rec["status"] == "ok", rec["reason"]
    assert rec["f"] == pytest.approx(420.0, rel=0.02)
    est = Intrinsics.centred(640, 480, 420.0, rec["k_pix"] * 420.0**2)
    assert ray_angle_error_deg(est, cam.intrinsics) < 0.2
    assert 0 < rec["confidence"] <= 1 and rec["n_lines"] >= 20

def test_mirror_convention(image):
    # a mirrored image has the same intrinsics (principal point at the centre)
    r1 = sv.calibrate_single_view(image)
    r2 = sv.calibrate_single_view(image[:, ::-1].copy())
    assert r2["f"] == pytest.approx(r1["f"], rel=0.02)
    assert r2["k"] == pytest.approx(r1["k"], rel=0.05)

def test_no_structure():
    rng = np.random.default_rng(0)
    import cv2

    noise = cv2.GaussianBlur((rng.random((360, 480)) * 255).astype(np.uint8), (0, 0), 3)
    rec = sv.calibrate_single_view(noise)
    assert rec["status"] == "failed" and "structure" in rec["reason"]
    assert np.isnan(rec["f"]) and rec["params"] is None

def test_parallel_lines_only(cam):
    # one family of parallel lines: k can be found but no orthogonal pair -> failed, reason says so
    arcs = [a for a in corner_line_arcs(cam) if np.ptp(a[:, 1]) > 2 * np.ptp(a[:, 0])]
    rec = sv.calibrate_from_arcs(arcs, 640, 480)
    assert rec["status"] in ("failed", "unreliable")
    if rec["status"] == "failed":
        assert "Manhattan" in rec["reason"] or "structure" in rec["reason"]

def test_undistort_image_straightens(cam, image):
    lam = -0.2 * (320 / 420.0) ** 2
    und = sv.undistort_image(image, lam, out_scale=320.0)  # zoomed in: no black border arcs
    assert und.shape == image.shape and und.dtype == image.dtype
    rec = sv.calibrate_single_view(und)
    assert abs(rec["lam"]) < 0.15 * abs(lam)

def test_inconsistent_triplet_is_unreliable(cam):
    # shear one line family by 2 %: its VP is no longer orthogonal to the other two (third-VP
    # angle about 1 deg, within ortho_tol_deg), so the triplet's pairwise focals disagree far
    # beyond their 1-sigma: the evidence contradicts itself -> unreliable, never ok
    arcs = corner_line_arcs(cam)
    rec0 = sv.calibrate_from_arcs(arcs, 640, 480)
    # exact arcs: rounding noise only (its size depends on the CPU's floating-point paths);
    # the sheared case is > 2.5
    assert rec0["manhattan"]["third"] is not None and rec0["triplet_inconsistency_sigma"] < 1e-2
    fam = [i for i, a in enumerate(arcs) if np.ptp(a[:, 1]) > 2 * np.ptp(a[:, 0])]  # the near-vertical family
    bent = [a + np.column_stack([0.02 * (a[:, 1] - 240.0), np.zeros(len(a))]) if i in fam else a for i, a in enumerate(arcs)]
    rec = sv.calibrate_from_arcs(bent, 640, 480)
    assert rec["manhattan"]["third_angle_deg"] < sv.SingleViewConf().ortho_tol_deg
    assert rec["triplet_inconsistency_sigma"] > 2.5 and rec["triplet_focal_spread"] > 0.05
    assert rec["status"] == "unreliable" and "triplet inconsistent" in rec["reason"]
