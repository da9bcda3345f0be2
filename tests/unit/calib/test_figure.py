"""The single-view calibration figure."""

import numpy as np

from webcam3d.calib.figure import MANHATTAN_COLOURS, arc_labels, single_view_figure
from webcam3d.calib.single_view import single_view_with_arcs


def test_arcs_of_the_room_corner_take_the_three_orthogonal_directions(image):
    rec, arcs = single_view_with_arcs(image)
    assert rec["status"] == "ok"
    labels = arc_labels(arcs, rec)
    m = rec["manhattan"]
    manhattan = {*m["pair"], m["third"]}
    assert len(labels) == len(arcs)
    assert np.mean([lab in manhattan for lab in labels]) > 0.8  # checkerboard lines run in the three directions
    assert len(set(labels.tolist()) & manhattan) == 3


def test_figure_is_the_image_beside_its_undistortion(image):
    rec, arcs = single_view_with_arcs(image)
    fig = single_view_figure(image, arcs, rec)
    h, w = image.shape[:2]
    assert fig.shape == (h, 2 * w, 3) and fig.dtype == np.uint8
    left = fig[:, :w].reshape(-1, 3)
    for colour in MANHATTAN_COLOURS:  # each orthogonal direction drawn
        assert (left == colour).all(1).sum() > 50


def test_failed_calibration_still_draws(image):
    rec = {"width": image.shape[1], "height": image.shape[0], "lam": float("nan"), "f": float("nan"), "status": "failed", "vps": []}
    arcs = [np.array([[10.5, 10.5], [20.5, 10.5], [30.5, 10.5]])]
    assert arc_labels(arcs, rec).tolist() == [-2]
    assert single_view_figure(image, arcs, rec).shape == (image.shape[0], 2 * image.shape[1], 3)
