"""Focal lengths from F: Bougnoux, one given the other, principal-point sensitivity."""

import numpy as np
import pytest

from scenes import pair_scene
from webcam3d.calib import focal
from webcam3d.camera import Camera, Intrinsics, fundamental_from_cameras


def test_bougnoux_known():
    a, b, _, _ = pair_scene(12)
    F = fundamental_from_cameras(a, b)
    T = lambda c: np.array([[1, 0, c[0]], [0, 1, c[1]], [0, 0, 1.0]])  # centred -> pixels
    Fc = T([960, 540]).T @ F @ T([640, 360])
    f2a, f2b = focal.bougnoux_f2(Fc)
    assert np.sqrt(f2a) == pytest.approx(900.0, rel=1e-9) and np.sqrt(f2b) == pytest.approx(1500.0, rel=1e-9)

def test_focal_given_other_exact():
    a, b, _, _ = pair_scene(12)
    F = fundamental_from_cameras(a, b)
    T = lambda c: np.array([[1, 0, c[0]], [0, 1, c[1]], [0, 0, 1.0]])  # noqa: E731
    sa, sb = 640.0, 960.0  # scaled coordinates as in calibrate_two_view
    Fs = np.diag([sb, sb, 1.0]) @ T([960, 540]).T @ F @ T([640, 360]) @ np.diag([sa, sa, 1.0])
    fb, resid = focal.focal_given_other(Fs, 900.0 / sa, "a")
    assert fb * sb == pytest.approx(1500.0, rel=1e-6) and resid < 1e-8
    fa, _ = focal.focal_given_other(Fs, 1500.0 / sb, "b")
    assert fa * sa == pytest.approx(900.0, rel=1e-6)

def test_pp_sensitivity_convention():
    a, b, _, _ = pair_scene(12)
    F = fundamental_from_cameras(a, b)
    T = lambda c, s: np.array([[s, 0, c[0]], [0, s, c[1]], [0, 0, 1.0]])  # noqa: E731
    Fs = T([960, 540], 960).T @ F @ T([640, 360], 640)
    Fs /= np.linalg.norm(Fs)
    assert focal.focal_pp_sensitivity(Fs, 0.0, 0.0) == pytest.approx(0.0, abs=1e-12)
    # moving the origins by d then evaluating at -d gives back the original F
    G = focal.shift_principal_points(focal.shift_principal_points(Fs, [0.01, -0.02], [0.03, 0.0]), [-0.01, 0.02], [-0.03, 0.0])
    assert np.abs(G - Fs * np.sign(G[2, 2] * Fs[2, 2])).max() < 1e-12
    # F with principal points off the centres: shifting to the true ones recovers the focals
    a2 = Camera("a", Intrinsics(1280, 720, 900.0, 652.0, 354.0), a.pose)
    F2 = fundamental_from_cameras(a2, b)
    F2s = T([960, 540], 960).T @ F2 @ T([640, 360], 640)
    f2 = focal.bougnoux_f2(focal.shift_principal_points(F2s / np.linalg.norm(F2s), [12 / 640, -6 / 640], [0, 0]))
    assert np.sqrt(f2[0]) * 640 == pytest.approx(900.0, rel=1e-9)
