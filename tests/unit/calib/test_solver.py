"""12-point solver of F with two division distortions, and its distorted Sampson error."""

import numpy as np
import pytest

from scenes import pair_scene
from webcam3d import geometry
from webcam3d.calib import solver
from webcam3d.calib.coords import centre_scale


def _rel(x, y):
    return abs(x - y) / abs(y)

def test_solve_12pt_exact():
    a, b, ua, ub = pair_scene(12)
    ca, sa = centre_scale(1280, 720)
    cb, sb = centre_scale(1920, 1080)
    F, la, lb, idx = solver.solve_12pt((ua - ca) / sa, (ub - cb) / sb)
    assert F.shape[1:] == (3, 3) and len(la) == len(lb) == len(idx) >= 1
    true_la = a.intrinsics.k * (sa / a.intrinsics.f) ** 2
    true_lb = b.intrinsics.k * (sb / b.intrinsics.f) ** 2
    j = np.argmin(np.abs(la - true_la))
    assert _rel(la[j], true_la) < 1e-6 and _rel(lb[j], true_lb) < 1e-6
    err = solver.sampson_distorted(F[j], la[j], lb[j], (ua - ca) / sa, (ub - cb) / sb, sa, sb)
    assert err.max() < 1e-6

def test_solve_12pt_shape_error():
    with pytest.raises(ValueError):
        solver.solve_12pt(np.zeros((3, 11, 2)), np.zeros((3, 11, 2)))


def test_sampson_distorted_without_distortion_is_the_sampson_distance():
    a, b, ua, ub = pair_scene(50, seed=2)
    rng = np.random.default_rng(0)
    qa, qb = (ua - [640, 360]) / 640 + rng.normal(0, 1e-3, ua.shape), (ub - [960, 540]) / 960
    F = rng.normal(size=(3, 3))
    err = solver.sampson_distorted(F, 0.0, 0.0, qa, qb)
    assert err.shape == (50,) and np.allclose(err, geometry.sampson_distance(F, qa, qb), rtol=1e-12)
    batch = solver.sampson_distorted(np.stack([F, 2 * F]), np.zeros(2), np.zeros(2), qa, qb)
    assert batch.shape == (2, 50) and np.allclose(batch, err, rtol=1e-12)
