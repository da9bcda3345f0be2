"""Vanishing points and the focal length from orthogonal ones."""

import numpy as np
import pytest

from webcam3d.calib import vanishing


def test_focal_from_vps():
    f = 1.3
    K = np.diag([f, f, 1.0])
    d1, d2 = np.array([1.0, 0.2, 0.7]), np.array([-0.7, 0.1, 1.0])
    d2 -= d1 * (d1 @ d2) / (d1 @ d1)
    assert vanishing.focal_from_vps(K @ d1, K @ d2) == pytest.approx(f, rel=1e-12)
    assert np.isnan(vanishing.focal_from_vps(np.array([1.0, 0, 0]), np.array([0, 1.0, 1])))

def _vps_of(R: np.ndarray, f: float) -> list[dict]:
    """Vanishing points (scaled coordinates, principal point at the origin) of the world axes."""
    K = np.diag([f, f, 1.0])
    return [{"v": (K @ R[:, i]) / np.linalg.norm(K @ R[:, i])} for i in range(3)]

def test_triplet_focal_spread_zero_for_orthogonal_and_positive_when_broken():
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("xyz", [25, -35, 10], degrees=True).as_matrix()
    vps = _vps_of(R, 1.3)
    assert vanishing.triplet_focal_spread(vps, (0, 1), 2) == pytest.approx(0.0, abs=1e-9)
    # a wrong third direction: the pairwise focals no longer agree
    bad = vps[:2] + [{"v": vps[2]["v"] + np.array([0.2, 0.0, 0.0])}]
    assert vanishing.triplet_focal_spread(bad, (0, 1), 2) > 0.05
    # a VP at infinity gives no pairwise focal: fewer than two -> NaN
    inf = vps[:2] + [{"v": np.array([0.0, 1.0, 0.0])}]
    assert np.isnan(vanishing.triplet_focal_spread(inf, (0, 1), 2))

def test_focal_pp_sensitivity_vp():
    from scipy.spatial.transform import Rotation

    vps = _vps_of(Rotation.from_euler("xyz", [5, -40, 0], degrees=True).as_matrix(), 1.3)
    v1, v2 = vps[0]["v"], vps[2]["v"]
    assert vanishing.focal_pp_sensitivity_vp(v1, v2, 0.0) == pytest.approx(0.0, abs=1e-12)
    s1, s2 = vanishing.focal_pp_sensitivity_vp(v1, v2, 0.01), vanishing.focal_pp_sensitivity_vp(v1, v2, 0.04)
    assert 0 < s1 < s2
    assert vanishing.focal_pp_sensitivity_vp(v1, np.array([1.0, 0.0, 0.0]), 0.01) == np.inf


def test_refine_distortion_recovers_lam_from_straightness_and_convergence(cam):
    from scenes import corner_line_arcs

    from webcam3d.calib.arc_distortion import pack
    from webcam3d.calib.coords import centre_scale

    arcs = corner_line_arcs(cam, noise=0.3, seed=2)
    c, s = centre_scale(cam.intrinsics.width, cam.intrinsics.height)
    lam_true = cam.intrinsics.k * (s / cam.intrinsics.f) ** 2
    arcs_q = [(a - c) / s for a in arcs]
    A = pack(arcs_q, np.array([len(a) for a in arcs], float))
    lines, mids, lens = vanishing.line_segments(A, lam_true, np.ones(len(arcs), bool))
    members = [np.asarray(vp["lines"]) for vp in vanishing.detect_vanishing_points(lines, mids, lens)]
    assert len(members) == 3
    lam = vanishing.refine_distortion(A, members, lam_true + 0.05, 0.08, (-0.7, 0.5))
    assert lam == pytest.approx(lam_true, abs=0.005)
    # the window bounds the search: a start far off stays within it
    assert vanishing.refine_distortion(A, members, lam_true + 0.3, 0.08, (-0.7, 0.5)) >= lam_true + 0.3 - 0.08 - 1e-9
