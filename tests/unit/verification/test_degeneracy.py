"""Tests of the F-degeneracy flag, the resampled-F stability and the inlier-support checks of
webcam3d.verification."""

from __future__ import annotations

import numpy as np
import pandas as pd

from webcam3d.camera import Camera, Intrinsics, Pose, fundamental_from_cameras
from webcam3d.verification import (
    ReliabilityConf,
    VerifyConf,
    degeneracy,
    epipole_angle_deg,
    epipoles,
    usable_F,
    verify_matches,
    verify_points,
)

W, H = 1280, 720
INTR = Intrinsics.centred(W, H, 1000.0, 0.0)


def _project(cam_a, cam_b, X, noise, rng):
    ua, _ = cam_a.project(X)
    ub, _ = cam_b.project(X)
    vis = cam_a.in_image(ua, 2) & cam_b.in_image(ub, 2)
    return ua[vis] + rng.normal(0, noise, ua[vis].shape), ub[vis] + rng.normal(0, noise, ub[vis].shape)


def _with_outliers(ua, ub, n_out, rng):
    xa = np.vstack([ua, rng.uniform([0, 0], [W, H], (n_out, 2))])
    xb = np.vstack([ub, rng.uniform([0, 0], [W, H], (n_out, 2))])
    return xa, xb


def _general(seed=0, noise=0.4):
    rng = np.random.default_rng(seed)
    a = Camera("a", INTR, Pose.look_at([0, -20, 5], [0, 0, 0]))
    b = Camera("b", INTR, Pose.look_at([12, -16, 6], [0, 0, 0]))
    ua, ub = _project(a, b, rng.uniform(-6, 6, (1200, 3)), noise, rng)
    return *_with_outliers(ua[:300], ub[:300], 150, rng), fundamental_from_cameras(a, b)


def _planar(seed=1):
    """A ground plane (z = 0) seen from two general positions: F is not determined."""
    rng = np.random.default_rng(seed)
    a = Camera("a", INTR, Pose.look_at([0, -20, 8], [0, 0, 0]))
    b = Camera("b", INTR, Pose.look_at([10, -18, 7], [0, 0, 0]))
    X = np.column_stack([rng.uniform(-10, 10, (1500, 2)), np.zeros(1500)])
    ua, ub = _project(a, b, X, 0.4, rng)
    return _with_outliers(ua[:300], ub[:300], 100, rng)


def _rotation(seed=2):
    """Pure rotation about the camera centre (a webcam panning): x_b = K R K^-1 x_a."""
    rng = np.random.default_rng(seed)
    a = Camera("a", INTR, Pose.look_at([0, -20, 5], [0, 0, 0]))
    b = Camera("b", INTR, Pose.look_at([0, -20, 5], [4, 0, 1]))
    ua, ub = _project(a, b, rng.uniform(-6, 6, (1200, 3)), 0.4, rng)
    return _with_outliers(ua[:300], ub[:300], 100, rng)


def test_general_scene_has_a_determined_f():
    xa, xb, _ = _general()
    v = verify_points(xa, xb, (W, H), (W, H), VerifyConf())
    assert v.status == "ok", v.reason
    assert v.f_status == "ok"
    c = v.checks
    assert c["homography_fraction"] < 0.9 and not c["zero_parallax"]
    assert c["bootstrap_sampson_px"] < 1.0 and c["bootstrap_epipole_deg"] < 5.0


def test_identical_views_are_flagged_zero_parallax_but_keep_their_matches():
    rng = np.random.default_rng(3)
    xa = rng.uniform([0, 0], [W, H], (300, 2))
    xb = xa + rng.normal(0, 0.3, xa.shape)
    m = pd.DataFrame({"xa": xa[:, 0], "ya": xa[:, 1], "xb": xb[:, 0], "yb": xb[:, 1], "score": np.ones(len(xa))})
    out, rec = verify_matches(m, (W, H), (W, H), VerifyConf())
    assert rec["f_status"] == "degenerate" and rec["zero_parallax"] is True
    assert "zero parallax" in rec["f_reason"] and "F undetermined" in rec["f_reason"]
    assert rec["n_inliers"] > 250 and len(out) == rec["n_inliers"]  # the matches are not discarded
    corners = np.array([[0, 0, 1], [W, 0, 1], [W, H, 1], [0, H, 1]], float)
    moved = corners @ np.asarray(rec["H"]).T
    assert np.abs(moved[:, :2] / moved[:, 2:] - corners[:, :2]).max() < 1.0  # H is the identity
    assert "zero parallax" in rec["reason"]


def test_planar_scene_is_degenerate_with_its_homography():
    xa, xb = _planar()
    v = verify_points(xa, xb, (W, H), (W, H), VerifyConf())
    assert v.f_status == "degenerate" and not v.checks["zero_parallax"]
    assert v.checks["homography_fraction"] >= 0.9
    assert "homography explains" in v.reason
    # the matches themselves are sound: most true inliers kept, status not failed
    assert v.n_inliers >= 250 and v.status in ("ok", "unreliable")


def test_pure_rotation_is_degenerate():
    xa, xb = _rotation()
    v = verify_points(xa, xb, (W, H), (W, H), VerifyConf())
    assert v.f_status == "degenerate", v.checks
    assert v.checks["homography_fraction"] >= 0.9


def test_degeneracy_is_symmetric_in_the_cameras():
    xa, xb = _planar()
    v = verify_points(xa, xb, (W, H), (W, H), VerifyConf())
    w = verify_points(xb, xa, (W, H), (W, H), VerifyConf())
    assert v.f_status == w.f_status == "degenerate"
    d = degeneracy(xa, xb, v.inliers, VerifyConf())
    assert d["H"].shape == (3, 3) and d["f_status"] == "degenerate"


def test_few_inliers_among_many_tentatives_are_unreliable():
    rng = np.random.default_rng(5)
    xa, xb, _ = _general(seed=6)
    keep = np.r_[np.arange(40), np.arange(300, 450)]  # 40 true inliers + 150 outliers
    xa, xb = _with_outliers(xa[keep], xb[keep], 150, rng)
    conf = VerifyConf(reliability=ReliabilityConf(max_log10_nfa=1e9, min_stability=0.0,
                                                  max_bootstrap_sampson_px=1e9, max_bootstrap_epipole_deg=90))
    v = verify_points(xa, xb, (W, H), (W, H), conf)
    assert v.status == "unreliable" and "% of" in v.reason
    relaxed = VerifyConf(reliability=ReliabilityConf(max_log10_nfa=1e9, min_stability=0.0, min_inlier_ratio=0.0,
                                                     max_bootstrap_sampson_px=1e9, max_bootstrap_epipole_deg=90))
    assert "% of" not in verify_points(xa, xb, (W, H), (W, H), relaxed).reason


def test_unstable_f_is_unreliable():
    """Wrong matches: random pairs with a handful of chance inliers give a resampled F that
    does not hold the inlier set (or a different epipole)."""
    rng = np.random.default_rng(7)
    xa, xb = rng.uniform([0, 0], [W, H], (120, 2)), rng.uniform([0, 0], [W, H], (120, 2))
    conf = VerifyConf(reliability=ReliabilityConf(max_log10_nfa=1e9, min_inliers=8, min_inlier_ratio=0.0,
                                                  min_hull_fraction=0.0, min_grid_cells=0, min_stability=0.0))
    v = verify_points(xa, xb, (W, H), (W, H), conf)
    assert v.status == "unreliable", v.reason
    assert "resampl" in v.reason


def test_epipole_helpers():
    _, _, F = _general()
    ea, eb = epipoles(F)
    assert np.allclose(F @ ea, 0, atol=1e-9) and np.allclose(F.T @ eb, 0, atol=1e-9)
    assert epipole_angle_deg(ea, -ea, (W, H)) < 1e-6  # sign-invariant
    assert epipole_angle_deg(np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), (W, H)) == np.float64(90.0) or \
        abs(epipole_angle_deg(np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), (W, H)) - 90.0) < 1e-9


def test_unstable_epipoles_flag_f_and_only_few_inliers_make_the_pair_unreliable():
    xa, xb, _ = _general(seed=8, noise=1.0)
    strict = dict(max_bootstrap_epipole_deg=1e-9)
    v = verify_points(xa, xb, (W, H), (W, H), VerifyConf(reliability=ReliabilityConf(**strict)))
    assert v.f_status == "unstable" and v.status == "ok", v.reason  # many inliers: matches kept as reliable
    assert "F poorly determined" in v.reason
    w = verify_points(xa, xb, (W, H), (W, H),
                      VerifyConf(reliability=ReliabilityConf(**strict, min_inliers_unstable_f=10_000)))
    assert w.status == "unreliable" and "epipoles unstable" in w.reason


def test_usable_f_reads_status_and_f_status():
    F = np.eye(3).tolist()
    assert usable_F({"status": "ok", "F": F}) is not None  # record from before f_status
    assert usable_F({"status": "ok", "F": F, "f_status": "ok"}).shape == (3, 3)
    assert usable_F({"status": "ok", "F": F, "f_status": "degenerate"}) is None
    assert usable_F({"status": "ok", "F": F, "f_status": "unstable"}, allow=("ok", "unstable")) is not None
    assert usable_F({"status": "unreliable", "F": F, "f_status": "ok"}) is None
    assert usable_F(None) is None and usable_F({"status": "ok", "F": None}) is None
