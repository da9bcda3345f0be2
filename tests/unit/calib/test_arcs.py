"""Line arcs of a grey image."""

import numpy as np
import pytest

from webcam3d.calib.arcs import detect_arcs


def test_many_edge_pixels():
    # more than 32767 edge pixels (cv2.remap map-size limit) must work
    img = np.zeros((400, 1200), np.uint8)
    img[(np.arange(400) // 5) % 2 == 1] = 255  # 80 stripes: about 80 x 1200 edge pixels
    arcs = detect_arcs(img)
    assert sum(len(a) for a in arcs) > 40000


def test_errors():
    with pytest.raises(ValueError):
        detect_arcs(np.zeros((10, 10, 3), np.uint8))
