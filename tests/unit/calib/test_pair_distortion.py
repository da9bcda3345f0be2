"""Distortions of a pair from a dominant homography."""

import numpy as np

from webcam3d.calib import pair_distortion
from webcam3d.calib import two_view as tv
from webcam3d.camera import Camera, Intrinsics, Pose, ray_angle_error_deg


def _rel(x, y):
    return abs(x - y) / abs(y)

def test_homography_distortion_on_a_planar_scene():
    # matches on one plane (ground, z = 0): F and the epipolar-only distortion estimate are
    # ill-conditioned; the homography model recovers both distortions
    rng = np.random.default_rng(11)
    ia, ib = Intrinsics.centred(1280, 720, 900.0, -0.3), Intrinsics.centred(1280, 720, 1000.0, -0.15)
    a = Camera("a", ia, Pose.look_at([0, -20, 8], [0, 0, 0]))
    b = Camera("b", ib, Pose.look_at([14, -14, 9], [2, 1, 0]))
    X = np.c_[rng.uniform(-15, 15, 6000), rng.uniform(-12, 15, 6000), np.zeros(6000)]
    ua, ub = a.project(X)[0], b.project(X)[0]
    m = a.in_image(ua) & b.in_image(ub)
    ua, ub = ua[m][:500] + rng.normal(0, 0.5, (500, 2)), ub[m][:500] + rng.normal(0, 0.5, (500, 2))
    sa = 640.0
    la, lb = -0.3 * (sa / 900) ** 2, -0.15 * (sa / 1000) ** 2
    c = np.array([640.0, 360.0])
    hd = pair_distortion.refine_homography_distortion((ua - c) / sa, (ub - c) / sa, 0.0, 0.0, sa, sa, 2.0, (-0.7, 1.0))
    assert _rel(hd["lam_a"], la) < 0.02 and _rel(hd["lam_b"], lb) < 0.03 and hd["rms_px"] < 1.6  # 2-D transfer error, noise in both images
    rec = tv.calibrate_two_view(ua, ub, (1280, 720), (1280, 720))
    assert rec["distortion_source"].startswith("homography") and rec["status"] != "ok"
    for est, true, f in ((rec["k_pix_a"], ia, 900.0), (rec["k_pix_b"], ib, 1000.0)):
        assert ray_angle_error_deg(Intrinsics.centred(1280, 720, f, est * f**2), true) < 0.1
    off = tv.calibrate_two_view(ua, ub, (1280, 720), (1280, 720), tv.TwoViewConf(homography_distortion=False))
    assert off["distortion_source"] == "fundamental"
