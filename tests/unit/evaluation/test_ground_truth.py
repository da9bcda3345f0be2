"""Ground truth: the synchronisation implied by cameras.json."""

from webcam3d.evaluation.ground_truth import gt_sync


def test_gt_sync_convention():
    gt = {"a": {"fps": 25.0, "t0": 2.0}, "b": {"fps": 10.0, "t0": 0.5}}
    s = gt_sync(gt, "a")
    assert s["a"] == (0.04, 0.0) and s["b"] == (0.1, -1.5)
