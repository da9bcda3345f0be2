"""Ground-truth conditioning of focal-from-F (webcam3d.calib.posedness)."""

import numpy as np
import pytest

from webcam3d.calib import posedness as ps
from webcam3d.camera import Camera, Intrinsics, Pose, fundamental_from_cameras


def _pair(target_b=(3.0, 0.0, -3.0), pp_a=(640.0, 360.0)):
    a = Camera("a", Intrinsics(1280, 720, 900.0, *pp_a), Pose.look_at([0, -20, 5], [0, 0, 0]))
    b = Camera("b", Intrinsics.centred(1920, 1080, 1500.0), Pose.look_at([15, -12, 8], target_b))
    return a, b


def _points(a, b, n=400, seed=0):
    X = np.random.default_rng(seed).uniform([-8, -8, -2], [8, 8, 6], (8 * n, 3))
    m = a.in_image(a.project(X)[0]) & b.in_image(b.project(X)[0])
    return X[m][:n]


def test_bougnoux_focals_px_exact_and_shape():
    a, b = _pair()
    F = fundamental_from_cameras(a, b)
    fa, fb, ax = ps.bougnoux_focals_px(F, (640, 360), (960, 540), (1280, 720), (1920, 1080))
    assert fa == pytest.approx(900.0, rel=1e-9) and fb == pytest.approx(1500.0, rel=1e-9) and ax > 0.1
    # swapping the cameras transposes F and swaps the focals
    fb2, fa2, _ = ps.bougnoux_focals_px(F.T, (960, 540), (640, 360), (1920, 1080), (1280, 720))
    assert (fa2, fb2) == pytest.approx((fa, fb), rel=1e-9)


def test_pp_tolerance_orders_geometries():
    good, bad = _pair(), _pair(target_b=(1.0, 0.0, 1.0))
    tol = []
    for a, b in (good, bad):
        F = fundamental_from_cameras(a, b)
        tol.append(ps.pp_tolerance_px(F, (640, 360), (960, 540), (1280, 720), (1920, 1080), (900.0, 1500.0)))
    assert tol[0] > 8.0 and tol[1] < 3.0


def test_noise_focal_error():
    a, b = _pair()
    X = _points(a, b)
    e0 = ps.noise_focal_error(a, b, X, noise_px=0.0, trials=3)
    assert e0.shape == (3, 2) and np.abs(e0).max() < 1e-6
    e = ps.noise_focal_error(a, b, X, noise_px=0.5, trials=20)
    assert 0 < np.nanmedian(np.abs(e)) < 0.05


def test_verdicts():
    a, b = _pair()
    rec = ps.focal_from_f_conditioning(a, b, _points(a, b), trials=20, plausible_pp_px=8.0)
    assert not rec["meant_to_fail"] and rec["pp_robust"], rec["reason"]
    assert not ps.focal_from_f_conditioning(a, b, None, plausible_pp_px=20.0)["pp_robust"]
    assert rec["focal_err_true_pp"] == pytest.approx([0.0, 0.0], abs=1e-6)
    # principal point 8 px off the centre: the centred assumption costs more than 5 %
    a2, b2 = _pair(target_b=(1.0, 0.0, 1.0), pp_a=(646.0, 355.0))
    rec = ps.focal_from_f_conditioning(a2, b2, _points(a2, b2), trials=20)
    assert rec["meant_to_fail"] and "centred principal points" in rec["reason"] and not rec["pp_robust"]
    rec = ps.focal_from_f_conditioning(a, b, None)
    assert rec["meant_to_fail"] and "fewer than 8" in rec["reason"]
