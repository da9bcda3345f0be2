"""Settings and checks shared by the sync tests."""

from __future__ import annotations

import numpy as np

from webcam3d.camera import fundamental_from_cameras
from webcam3d.geometry import homography_dlt
from webcam3d.sync import SyncConf

CONF = SyncConf(search_range_s=130.0, check_static=False)  # the static-F vetting has its own test


def _check_accuracy(r, truth, tol_frames=0.5):
    """Mapping error over the sequence below tol_frames (frames of b, 15 fps; 0.5 px noise)."""
    assert r["status"] == "ok", r["reason"]
    assert abs(r["a"] / truth["a"] - 1) < 1e-3
    # error of the mapping over the whole sequence, frames of camera b (the slower one here)
    fa = np.arange(0, 1500)
    err = np.abs(r["a"] * fa + r["b"] - (truth["a"] * fa + truth["b"]))
    assert err.max() < tol_frames


def _two_view_record(ca, cb, status="unreliable"):
    """A calib_two_view.json-like record of cameras ca, cb: F on undistorted pixels, k_pix, no focal."""
    rec = {"status": status, "reason": "focal from F unstable", "F": fundamental_from_cameras(ca, cb), "n_inliers": 500}
    for side, c in (("a", ca), ("b", cb)):
        i = c.intrinsics
        rec |= {f"k_pix_{side}": i.k / i.f**2, f"cx_{side}": i.cx, f"cy_{side}": i.cy, f"f_{side}": None}
    return rec


def ground_homography(ca, cb, z: float = 0.0):
    """Homography x_b ~ H x_a induced by the plane Z = z (exact, from projected grid points)."""
    g = np.stack(np.meshgrid(np.linspace(-15, 15, 7), np.linspace(-15, 15, 7)), -1).reshape(-1, 2)
    X = np.column_stack([g, np.full(len(g), z)])
    ua, _ = ca.project(X)
    ub, _ = cb.project(X)
    return homography_dlt(ua, ub)
