"""Line arcs of a grey image: LSD segments chained into circles."""

import cv2
import numpy as np
import pytest

from webcam3d.calib.arcs import detect_arcs
from webcam3d.calib.coords import centre_scale
from webcam3d.geometry import undistort_normalized


def _line_rms_after_undistortion(arc: np.ndarray, lam: float, width: int, height: int) -> float:
    """RMS distance (px) of the arc's points from their TLS line after undistortion with lam."""
    c, s = centre_scale(width, height)
    u = undistort_normalized((arc - c) / s, lam) * s
    d = u - u.mean(0)
    return float(np.sqrt(np.linalg.svd(d, compute_uv=False)[-1] ** 2 / len(d)))


def test_arcs_of_a_distorted_checkerboard_room_are_its_straight_lines(cam, image):
    arcs = detect_arcs(image)
    width, height = image.shape[1], image.shape[0]
    lam = cam.intrinsics.k * (max(width, height) / 2 / cam.intrinsics.f) ** 2
    rms = np.array([_line_rms_after_undistortion(a, lam, width, height) for a in arcs])
    bent = np.array([_line_rms_after_undistortion(a, 0.0, width, height) for a in arcs])
    assert len(arcs) >= 30
    assert np.median(rms) < 0.3 and np.mean(rms < 1.0) > 0.9  # straight under the true distortion
    assert np.median(bent) > 3 * np.median(rms)  # and visibly curved in the image


def test_a_curved_edge_is_one_arc_not_its_chords():
    # a circle of radius 900 px through the image: LSD splits it into chords, the chain joins them
    img = np.full((480, 640), 60, np.uint8)
    cv2.circle(img, (320, 1300), 900, 200, -1, lineType=cv2.LINE_AA, shift=0)
    arcs = detect_arcs(img)
    longest = max(arcs, key=lambda a: np.ptp(a[:, 0]))
    assert np.ptp(longest[:, 0]) > 0.8 * 640
    r = np.hypot(longest[:, 0] - 320.5, longest[:, 1] - 1300.5)
    assert np.abs(r - 900).max() < 1.5


def test_many_edge_points():
    # more than 32767 sample points (cv2.remap map-size limit) must work
    img = np.zeros((400, 1200), np.uint8)
    img[(np.arange(400) // 5) % 2 == 1] = 255  # 79 step edges across the image
    arcs = detect_arcs(img)
    assert sum(len(a) for a in arcs) > 40000


def test_no_segments_no_arcs():
    assert detect_arcs(np.full((100, 120), 128, np.uint8)) == []


def test_errors():
    with pytest.raises(ValueError):
        detect_arcs(np.zeros((10, 10, 3), np.uint8))
