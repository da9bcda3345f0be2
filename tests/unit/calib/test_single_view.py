"""Single-view calibration: arcs -> division parameter, vanishing points -> focal length."""

import numpy as np
import pytest

from scenes import corner_camera, corner_line_arcs, render_corner
from webcam3d.calib import single_view as sv
from webcam3d.camera import Intrinsics, ray_angle_error_deg


@pytest.fixture(scope="module")
def cam():
    return corner_camera(640, 480, f=420.0, k=-0.2)


@pytest.fixture(scope="module")
def image(cam):
    return render_corner(cam)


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


def test_arc_lambda_candidates_exact(cam):
    arcs = corner_line_arcs(cam)
    c, s = np.array([320.0, 240.0]), 320.0
    lam = sv.arc_lambda_candidates([(a - c) / s for a in arcs])
    true = -0.2 * (s / 420.0) ** 2
    assert np.nanmedian(np.abs(lam / true - 1)) < 1e-6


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


def test_errors():
    with pytest.raises(ValueError):
        sv.detect_arcs(np.zeros((10, 10, 3), np.uint8))
    with pytest.raises(ValueError):
        sv.estimate_division([], np.zeros(0), 1.0)


def test_focal_from_vps():
    f = 1.3
    K = np.diag([f, f, 1.0])
    d1, d2 = np.array([1.0, 0.2, 0.7]), np.array([-0.7, 0.1, 1.0])
    d2 -= d1 * (d1 @ d2) / (d1 @ d1)
    assert sv.focal_from_vps(K @ d1, K @ d2) == pytest.approx(f, rel=1e-12)
    assert np.isnan(sv.focal_from_vps(np.array([1.0, 0, 0]), np.array([0, 1.0, 1])))


def test_undistort_image_straightens(cam, image):
    lam = -0.2 * (320 / 420.0) ** 2
    und = sv.undistort_image(image, lam, out_scale=320.0)  # zoomed in: no black border arcs
    assert und.shape == image.shape and und.dtype == image.dtype
    rec = sv.calibrate_single_view(und)
    assert abs(rec["lam"]) < 0.15 * abs(lam)


def test_many_edge_pixels():
    # more than 32767 edge pixels (cv2.remap map-size limit) must work
    img = np.zeros((400, 1200), np.uint8)
    img[(np.arange(400) // 5) % 2 == 1] = 255  # 80 stripes: about 80 x 1200 edge pixels
    arcs = sv.detect_arcs(img)
    assert sum(len(a) for a in arcs) > 40000


def _vps_of(R: np.ndarray, f: float) -> list[dict]:
    """Vanishing points (scaled coordinates, principal point at the origin) of the world axes."""
    K = np.diag([f, f, 1.0])
    return [{"v": (K @ R[:, i]) / np.linalg.norm(K @ R[:, i])} for i in range(3)]


def test_triplet_focal_spread_zero_for_orthogonal_and_positive_when_broken():
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("xyz", [25, -35, 10], degrees=True).as_matrix()
    vps = _vps_of(R, 1.3)
    assert sv.triplet_focal_spread(vps, (0, 1), 2) == pytest.approx(0.0, abs=1e-9)
    # a wrong third direction: the pairwise focals no longer agree
    bad = vps[:2] + [{"v": vps[2]["v"] + np.array([0.2, 0.0, 0.0])}]
    assert sv.triplet_focal_spread(bad, (0, 1), 2) > 0.05
    # a VP at infinity gives no pairwise focal: fewer than two -> NaN
    inf = vps[:2] + [{"v": np.array([0.0, 1.0, 0.0])}]
    assert np.isnan(sv.triplet_focal_spread(inf, (0, 1), 2))


def test_focal_pp_sensitivity_vp():
    from scipy.spatial.transform import Rotation

    vps = _vps_of(Rotation.from_euler("xyz", [5, -40, 0], degrees=True).as_matrix(), 1.3)
    v1, v2 = vps[0]["v"], vps[2]["v"]
    assert sv.focal_pp_sensitivity_vp(v1, v2, 0.0) == pytest.approx(0.0, abs=1e-12)
    s1, s2 = sv.focal_pp_sensitivity_vp(v1, v2, 0.01), sv.focal_pp_sensitivity_vp(v1, v2, 0.04)
    assert 0 < s1 < s2
    assert sv.focal_pp_sensitivity_vp(v1, np.array([1.0, 0.0, 0.0]), 0.01) == np.inf


def test_inconsistent_triplet_is_unreliable(cam):
    # shear one line family by 2 %: its VP is no longer orthogonal to the other two (third-VP
    # angle about 1 deg, within ortho_tol_deg), so the triplet's pairwise focals disagree far
    # beyond their 1-sigma: the evidence contradicts itself -> unreliable, never ok
    arcs = corner_line_arcs(cam)
    rec0 = sv.calibrate_from_arcs(arcs, 640, 480)
    # exact arcs: rounding noise only, which depends on the CPU's floating-point paths
    # (1.3e-3 sigma on an AMD EPYC, < 1e-3 on the earlier machines); the sheared case is > 2.5
    assert rec0["manhattan"]["third"] is not None and rec0["triplet_inconsistency_sigma"] < 1e-2
    fam = [i for i, a in enumerate(arcs) if np.ptp(a[:, 1]) > 2 * np.ptp(a[:, 0])]  # the near-vertical family
    bent = [a + np.column_stack([0.02 * (a[:, 1] - 240.0), np.zeros(len(a))]) if i in fam else a for i, a in enumerate(arcs)]
    rec = sv.calibrate_from_arcs(bent, 640, 480)
    assert rec["manhattan"]["third_angle_deg"] < sv.SingleViewConf().ortho_tol_deg
    assert rec["triplet_inconsistency_sigma"] > 2.5 and rec["triplet_focal_spread"] > 0.05
    assert rec["status"] == "unreliable" and "triplet inconsistent" in rec["reason"]
