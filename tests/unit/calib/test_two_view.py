"""Two-view calibration: LO-RANSAC + refinement, distortions, focal lengths from F, anchors."""

import numpy as np
import pytest

from scenes import pair_scene, webcam_pair
from webcam3d.calib import two_view as tv
from webcam3d.camera import Camera, Intrinsics, Pose, fundamental_from_cameras, ray_angle_error_deg


def _rel(x, y):
    return abs(x - y) / abs(y)

def test_calibrate_exact():
    import time

    a, b, ua, ub = pair_scene(300)
    cpu = time.process_time()
    rec = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080))
    cpu = time.process_time() - cpu
    assert rec["status"] == "ok", rec["reason"]
    assert _rel(rec["f_a"], 900.0) < 1e-6 and _rel(rec["f_b"], 1500.0) < 1e-6
    assert _rel(rec["k_a"], -0.25) < 1e-6 and _rel(rec["k_b"], -0.1) < 1e-6
    assert rec["params_a"] == pytest.approx([900.0, 640.0, 360.0, -0.25], rel=1e-6)
    Fg = fundamental_from_cameras(a, b)
    F = rec["F"] * np.sign(rec["F"][2, 2] * Fg[2, 2])
    assert np.abs(F - Fg).max() < 1e-6  # F acts on undistorted pinhole pixels
    assert rec["n_inliers"] == 300 and cpu < 5  # CPU time: the wall clock depends on the machine's load

def test_calibrate_noise_outliers():
    a, b, ua, ub = pair_scene(400, seed=3)
    rng = np.random.default_rng(7)
    ua = ua + rng.normal(0, 0.5, ua.shape)
    ub = ub + rng.normal(0, 0.5, ub.shape)
    out = rng.random(len(ua)) < 0.25
    ub[out] = rng.uniform([0, 0], [1920, 1080], (out.sum(), 2))
    rec = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080))
    assert rec["status"] == "ok", rec["reason"]
    assert _rel(rec["f_a"], 900.0) < 0.05 and _rel(rec["f_b"], 1500.0) < 0.05
    # distortion quality: estimated k_pix with the true focal (k = k_pix f^2)
    est_a = Intrinsics.centred(1280, 720, 900.0, rec["k_pix_a"] * 900.0**2)
    est_b = Intrinsics.centred(1920, 1080, 1500.0, rec["k_pix_b"] * 1500.0**2)
    assert ray_angle_error_deg(est_a, a.intrinsics) < 0.2
    assert ray_angle_error_deg(est_b, b.intrinsics) < 0.2
    inl = np.array(rec["inliers"])
    assert (inl & out).sum() < 0.05 * out.sum() and (inl & ~out).sum() > 0.9 * (~out).sum()
    assert 0.3 < rec["rms_sampson_px"] < 0.8

def test_swap_convention():
    a, b, ua, ub = pair_scene(200, seed=5)
    r1 = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080))
    r2 = tv.calibrate_two_view(ub, ua, (1920, 1080), (1280, 720))
    assert r2["k_a"] == pytest.approx(r1["k_b"], rel=1e-6) and r2["k_b"] == pytest.approx(r1["k_a"], rel=1e-6)
    assert r2["f_a"] == pytest.approx(r1["f_b"], rel=1e-6) and r2["f_b"] == pytest.approx(r1["f_a"], rel=1e-6)
    F1, F2 = r1["F"], r2["F"].T
    assert np.abs(F1 - F2 * np.sign(F1[2, 2] * F2[2, 2])).max() < 1e-6

def test_degenerate_coplanar_axes():
    # both optical axes pass through the origin: coplanar, focal lengths not determined by F
    rng = np.random.default_rng(2)
    ia, ib = Intrinsics.centred(1280, 720, 900.0, -0.2), Intrinsics.centred(1280, 720, 1100.0, -0.1)
    a = Camera("a", ia, Pose.look_at([0, -20, 5], [0, 0, 0]))
    b = Camera("b", ib, Pose.look_at([15, -12, 8], [0, 0, 0]))
    X = rng.uniform([-8, -8, -2], [8, 8, 6], (2000, 3))
    ua, ub = a.project(X)[0], b.project(X)[0]
    m = a.in_image(ua) & b.in_image(ub)
    ua, ub = ua[m][:300] + rng.normal(0, 0.3, (300, 2)), ub[m][:300] + rng.normal(0, 0.3, (300, 2))
    rec = tv.calibrate_two_view(ua, ub, (1280, 720), (1280, 720))
    assert rec["status"] in ("unreliable", "failed")
    assert "coplanar" in rec["reason"] or "unstable" in rec["reason"] or "impossible" in rec["reason"]

def test_too_few_and_small_coverage():
    a, b, ua, ub = pair_scene(20)
    rec = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080))
    assert rec["status"] == "failed" and "too few" in rec["reason"]
    a, b, ua, ub = pair_scene(2000, seed=1)
    small = (np.abs(ua - [640, 360]) < [60, 40]).all(1)
    rec = tv.calibrate_two_view(ua[small], ub[small], (1280, 720), (1920, 1080))
    assert rec["status"] in ("unreliable", "failed")

def test_input_errors():
    with pytest.raises(ValueError):
        tv.calibrate_two_view(np.zeros((20, 2)), np.zeros((19, 2)), (10, 10), (10, 10))

def test_anchored_focal():
    ua, ub = webcam_pair(0)
    pure = tv.calibrate_two_view(ua, ub, (1920, 1080), (1280, 720))
    assert pure["status"] in ("unreliable", "failed") and pure["focal_source"] == "two-view"
    rec = tv.calibrate_two_view(ua, ub, (1920, 1080), (1280, 720), f_known_a=(1500.0, 15.0))
    assert rec["status"] == "ok", rec["reason"]
    assert rec["focal_source"].startswith("f_a from single view") and rec["f_a"] == 1500.0
    assert rec["anchored"]["focal_pp_sensitivity"] < 0.1  # one known focal: robust to the principal points
    assert _rel(rec["f_b"], 1000.0) < 0.03 and rec["params_b"][3] == pytest.approx(rec["lam_b"] * (rec["f_b"] / 640) ** 2)
    # the pure values stay in the record
    assert rec["f_a_two_view"] == pure["f_a_two_view"] or np.isnan(pure["f_a_two_view"])

def test_stability_checks():
    # nearly meeting optical axes, exact centred principal points: the two-focal solution is
    # right here, but it would move by 61 % with a 1 % principal-point error -> unreliable
    a, b, ua, ub = pair_scene(300, target_b=(1.0, 0.0, 1.0))
    rec = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080))
    assert rec["status"] == "unreliable" and "principal points" in rec["reason"]
    assert rec["focal_pp_sensitivity"] > 0.3
    assert _rel(rec["f_a"], 900.0) < 1e-4  # the values are kept
    a, b, ua, ub = pair_scene(300)
    rec = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080))
    assert rec["focal_pp_sensitivity"] < 0.1 and max(rec["focal_bootstrap_spread"]) < 1e-6

def test_few_matches_mostly_outliers_do_not_crash():
    rng = np.random.default_rng(9)
    a, b, ua, ub = pair_scene(10)
    ua = np.r_[ua, rng.uniform([0, 0], [1280, 720], (40, 2))]
    ub = np.r_[ub, rng.uniform([0, 0], [1920, 1080], (40, 2))]
    rec = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080), tv.TwoViewConf(max_iters=2000))
    assert rec["status"] == "failed" and rec["reason"]

def test_distortion_cross_check_with_single_view():
    assert tv.distortion_disagreement(-0.1, -0.1, 1280, 720) == 0.0
    d = tv.distortion_disagreement(-0.1, 0.0, 1280, 720)  # corner r = 1.147 (scaled), s = 640
    assert d == pytest.approx((1.1471 / (1 - 0.1 * 1.1471**2) - 1.1471) * 640, rel=1e-3)
    a, b, ua, ub = pair_scene(300)
    la = a.intrinsics.k * (640 / 900.0) ** 2
    good = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080), lam_single_a=la * 1.02)
    assert good["status"] == "ok" and good["distortion_vs_single_a_px"] < 5.0  # 2 % off: 3.5 px at the corner
    bad = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080), lam_single_a=0.3 * la)
    assert bad["status"] == "unreliable" and "disagrees with its single-view" in bad["reason"]

def test_record_says_which_method_gave_each_focal():
    # well posed pair: both focals from F, the pure sub-record equals the product
    a, b, ua, ub = pair_scene(300)
    rec = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080))
    assert rec["focal_method_a"] == rec["focal_method_b"] == "two_view"
    assert rec["pure"]["status"] == rec["status"] == "ok"
    assert rec["pure"]["f_a"] == rec["f_a"] and rec["pure"]["k_b"] == pytest.approx(rec["k_b"])
    # ill-posed pair with a known focal of a: f_a from the single view, f_b from F given it; the
    # pure two-view result (status, reason, focals) is kept in "pure"
    ua, ub = webcam_pair(0)
    rec = tv.calibrate_two_view(ua, ub, (1920, 1080), (1280, 720), f_known_a=(1500.0, 15.0))
    assert rec["status"] == "ok", rec["reason"]
    assert (rec["focal_method_a"], rec["focal_method_b"]) == ("single_view", "from_F_given_other")
    assert rec["pure"]["status"] in ("unreliable", "failed") and rec["pure"]["reason"] != "ok"
    assert rec["pure"]["f_a"] == rec["f_a_two_view"] or np.isnan(rec["pure"]["f_a"])
    # swapped roles: the known camera is b
    rec2 = tv.calibrate_two_view(ub, ua, (1280, 720), (1920, 1080), f_known_b=(1500.0, 15.0))
    assert (rec2["focal_method_a"], rec2["focal_method_b"]) == ("from_F_given_other", "single_view")
    assert rec2["f_a"] == pytest.approx(rec["f_b"], rel=0.01)
    # no focal at all: both methods None
    bad = tv.calibrate_two_view(ua[:10], ub[:10], (1920, 1080), (1280, 720))
    assert bad["focal_method_a"] is None and bad["focal_method_b"] is None and bad["pure"] is None

def test_anchored_camera_keeps_its_single_view_distortion():
    ua, ub = webcam_pair(0)
    lam_a = -0.2 * (960 / 1500.0) ** 2  # the true distortion of a (scaled coordinates), as a single view gives it
    rec = tv.calibrate_two_view(ua, ub, (1920, 1080), (1280, 720), f_known_a=(1500.0, 15.0), lam_single_a=lam_a)
    assert rec["status"] == "ok", rec["reason"]
    assert rec["anchored"]["lam_known_held"] and rec["lam_a"] == lam_a
    assert rec["distortion_vs_single_a_px"] == pytest.approx(0.0, abs=1e-9)
    # a wrong single-view distortion no longer fits the matches: not ok
    wrong = tv.calibrate_two_view(ua, ub, (1920, 1080), (1280, 720), f_known_a=(1500.0, 15.0), lam_single_a=lam_a + 0.1)
    assert wrong["status"] != "ok"

def test_line_distortion_adopted_only_when_the_matches_accept_it():
    # noisy well-posed pair: the true distortion (as straight lines over the whole image give it)
    # is accepted by the matches; one that moves the image corner by ~40 px is refused
    a, b, ua, ub = pair_scene(400, seed=3)
    rng = np.random.default_rng(1)
    ua, ub = ua + rng.normal(0, 0.5, ua.shape), ub + rng.normal(0, 0.5, ub.shape)
    lam_a = -0.25 * (640 / 900.0) ** 2
    rec = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080), lam_lines_a=lam_a)
    assert rec["distortion_source_a"] == "lines (single view)" and rec["distortion_source_b"] == "pair"
    assert rec["lam_a"] == lam_a and rec["line_distortion"]["increase"]["a"] < 0.25
    assert rec["status"] == "ok", rec["reason"]
    wrong = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080), lam_lines_a=lam_a + 0.08)
    assert wrong["distortion_source_a"] == "pair" and wrong["line_distortion"]["increase"]["a"] > 0.25
    assert abs(wrong["lam_a"] - lam_a) < 0.02
    # off: never adopted
    off = tv.calibrate_two_view(ua, ub, (1280, 720), (1920, 1080), tv.TwoViewConf(line_distortion_max_cost_increase=0.0), lam_lines_a=lam_a)
    assert off["distortion_source_a"] == "pair" and "line_distortion" not in off
