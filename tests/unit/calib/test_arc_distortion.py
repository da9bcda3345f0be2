"""Division parameter from line arcs."""

import numpy as np
import pytest

from scenes import corner_line_arcs
from webcam3d.calib import arc_distortion


def test_arc_lambda_candidates_exact(cam):
    arcs = corner_line_arcs(cam)
    c, s = np.array([320.0, 240.0]), 320.0
    lam = arc_distortion.arc_lambda_candidates([(a - c) / s for a in arcs])
    true = -0.2 * (s / 420.0) ** 2
    assert np.nanmedian(np.abs(lam / true - 1)) < 1e-6


def test_errors():
    with pytest.raises(ValueError):
        arc_distortion.estimate_division([], np.zeros(0), 1.0)
