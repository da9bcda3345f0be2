"""LO-RANSAC sample counts and the bootstrap spread of the focal lengths."""

import numpy as np

from scenes import pair_scene
from webcam3d.calib import robust
from webcam3d.calib.coords import centre_scale
from webcam3d.calib.solver import SAMPLE_SIZE


def test_bootstrap_spread_grows_with_noise():
    a, b, ua, ub = pair_scene(300, seed=4)
    ca, sa = centre_scale(1280, 720)
    cb, sb = centre_scale(1920, 1080)
    la, lb = a.intrinsics.k * (sa / 900.0) ** 2, b.intrinsics.k * (sb / 1500.0) ** 2
    f0 = np.array([900.0 / sa, 1500.0 / sb])
    exact = robust.bootstrap_focals((ua - ca) / sa, (ub - cb) / sb, la, lb, 20)
    assert exact.shape == (20, 2) and np.allclose(exact, f0, rtol=1e-6)
    rng = np.random.default_rng(0)
    spreads = []
    for sd in (0.5, 3.0):
        na, nb = ua + rng.normal(0, sd, ua.shape), ub + rng.normal(0, sd, ub.shape)
        spreads.append(robust.bootstrap_spread(robust.bootstrap_focals((na - ca) / sa, (nb - cb) / sb, la, lb, 40), f0).max())
    assert 0 < spreads[0] < spreads[1]
    assert robust.bootstrap_spread(np.full((10, 2), np.nan), f0).tolist() == [np.inf, np.inf]

def test_ransac_needed_edge_cases():
    # a tiny inlier fraction (w**12 below the float resolution next to 1) must not overflow
    assert robust._ransac_needed(0.03, 0.999, 20000) == 20000
    assert robust._ransac_needed(0.0, 0.999, 20000) == 20000
    assert robust._ransac_needed(1.0, 0.999, 20000) == SAMPLE_SIZE
    n = robust._ransac_needed(0.8, 0.999, 20000)
    assert n == int(np.ceil(np.log(0.001) / np.log(1 - 0.8**12)))
