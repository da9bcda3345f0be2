"""Report figures: the undistorted background."""

from __future__ import annotations

import cv2
import numpy as np

from webcam3d.report.figures import undistort_image


def test_undistort_image_straightens_lines():
    """A straight line imaged through the division model is curved; undistorting with the
    same k straightens it again (pinhole f, cx, cy unchanged)."""
    from webcam3d.camera import Intrinsics

    i = Intrinsics(320, 240, 200.0, 160.0, 120.0, -0.3)
    img = np.zeros((240, 320, 3), np.uint8)
    xs = np.linspace(-0.7, 0.7, 400)
    uv = i.normalized_to_pixels(np.column_stack([xs, np.full_like(xs, 0.45)]))
    for u, v in uv.astype(int):
        cv2.circle(img, (u, v), 1, (255, 255, 255), -1)
    und = undistort_image(img, i.f, i.cx, i.cy, i.k)
    rows = [np.nonzero(und[:, x, 0] > 128)[0].mean() for x in range(60, 260, 20) if (und[:, x, 0] > 128).any()]
    assert np.ptp(rows) < 3.0  # straight again
    rows_d = [np.nonzero(img[:, x, 0] > 128)[0].mean() for x in range(60, 260, 20)]
    assert np.ptp(rows_d) > 4.0  # and it was curved
