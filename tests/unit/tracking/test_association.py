"""Tests of webcam3d.tracking.association (MultiTracker): reported boxes, merged blobs,
splits, identities through crossings."""

from __future__ import annotations

import numpy as np
import pytest

from webcam3d.evaluation.tracking import evaluate
from webcam3d.tracking import MultiTracker, TrackerConf, reported, track_video

from .helpers import FAST, square, make_video


def test_tracks_report_the_box_and_filter_the_centroid():
    """MultiTracker: the Kalman state follows columns 0-1 (centroid), the rows it writes are
    the reported box (columns 5-8, reported()) where set."""
    rng = np.random.default_rng(3)
    mt = MultiTracker(TrackerConf())
    for f in range(30):
        c = np.array([20.0 + 2 * f, 50.0])
        box = c + rng.uniform(-4, 4, 2)  # a jittery box middle, 3 px right of the centroid
        mt.step(f, np.array([[*c, 10, 30, 100, box[0] + 3, box[1], 12, 30]]))
    np.testing.assert_allclose(mt.x[0], [78.0, 50.0, 2.0, 0.0], atol=1e-3)
    t = mt.finish()
    assert (t.w == 12).all() and np.all(np.abs(t.x - (23.0 + 2 * t.frame)) <= 4)
    assert np.abs(t.x - (23.0 + 2 * t.frame)).max() > 1
    np.testing.assert_array_equal(reported(np.array([[1.0, 2, 3, 4, 5] + [np.nan] * 4])), [[1.0, 2, 3, 4]])


def _walk_together(tracker: MultiTracker) -> None:
    """Objects A and B (8 x 8 px) side by side moving right; B closes in from 20 px to 10 px
    (frames 0-9), then for frames 10-19 they are one blob (box 18 x 8 around both), then part."""
    for f in range(30):
        xa = 20.0 + 2 * f
        off = 20.0 - f if f < 10 else (10.0 if f < 20 else 10.0 + (f - 19))
        (ax, ay), (bx, by) = square(xa, 50.0), square(xa + off, 50.0)
        if 10 <= f < 20:
            dets = np.array([[xa + off / 2, 50.0, off + 8, 8, 100]])
            row = np.zeros(len(ax) + len(bx), int)
        else:
            dets = np.array([[xa, 50.0, 8, 8, 100], [xa + off, 50.0, 8, 8, 100]])
            row = np.r_[np.zeros(len(ax), int), np.ones(len(bx), int)]
        tracker.step(f, dets, (row, np.r_[ax, bx], np.r_[ay, by]))


def test_split_merged_blob_measures_each_track():
    """A blob holding two tracks' predictions and big enough for both is split: each track is
    measured at its own part (identities kept); without split_area_ratio they coast (no rows)."""
    mt = MultiTracker(TrackerConf(split_area_ratio=0))
    _walk_together(mt)
    coast = mt.finish()
    assert not coast.frame.between(10, 19).any()
    assert coast.track_id.nunique() == 3  # B coasted at its closing-in speed and was lost
    mt = MultiTracker(TrackerConf(split_area_ratio=2.0, split_min_aspect=0))
    _walk_together(mt)
    t = mt.finish()
    assert t.track_id.nunique() == 2
    a_id = t[(t.frame == 5)].sort_values("x").track_id.iloc[0]
    for f in (12, 19, 25):
        g = t[t.frame == f].set_index("track_id")
        xa = 20.0 + 2 * f
        off = 10.0 if f < 20 else 10.0 + (f - 19)
        assert len(g) == 2
        assert g.loc[a_id, "x"] == pytest.approx(xa, abs=0.6)  # A's part, A's identity
        b_id = next(i for i in g.index if i != a_id)
        assert g.loc[b_id, "x"] == pytest.approx(xa + off, abs=0.6)
        assert g.loc[a_id, "w"] == pytest.approx(8.0)  # the track's own size, not the blob's
    # too small a blob for two (a duplicate pair on one object): no split
    small = MultiTracker(TrackerConf(split_area_ratio=3.0, split_min_aspect=0))
    _walk_together(small)
    assert not small.finish().frame.between(10, 19).any()
    # square (not upright) members with the default split_min_aspect 2: no split
    wide = MultiTracker(TrackerConf(split_area_ratio=2.0))
    _walk_together(wide)
    assert not wide.finish().frame.between(10, 19).any()


def _pass_behind(tracker: MultiTracker) -> None:
    """A (20 x 20 px) moves right along y = 50 while B (6 x 6 px), detected on its own,
    moves left along y = 54 and passes in front of or behind it: in frames 25-35 B's centre
    lies inside A's box, each with its own detection."""
    for f in range(40):
        a, b = (20.0 + f, 50.0), (80.0 - f, 54.0)
        tracker.step(f, np.array([[*a, 20, 20], [*b, 6, 6]]))


def test_merge_rule_unclaimed_keeps_an_object_detected_on_its_own():
    """A box that holds a second track's prediction is a merged blob under merge_rule
    "inside" (both coast, B's track breaks); under "unclaimed" B's own detection claims B,
    and both tracks are measured throughout with their identities. One blob holding both
    predictions is a merge under either rule."""
    inside = MultiTracker(TrackerConf(merge_rule="inside"))
    _pass_behind(inside)
    t = inside.finish()
    assert t.track_id.nunique() == 3 and not t[t.track_id == 0].frame.between(25, 35).any()
    mt = MultiTracker(TrackerConf(merge_rule="unclaimed"))
    _pass_behind(mt)
    t = mt.finish()
    assert t.track_id.nunique() == 2 and len(t) == 80
    a_id = t[(t.frame == 0) & (t.x == 20.0)].track_id.item()
    assert (t[t.track_id == a_id].y == 50.0).all()
    for rule in ("inside", "unclaimed"):
        walk = MultiTracker(TrackerConf(merge_rule=rule))
        _walk_together(walk)
        assert not walk.finish().frame.between(10, 19).any()
    with pytest.raises(ValueError, match="merge_rule"):
        TrackerConf(merge_rule="nearest")


def _box_pixels(cx: float, cy: float, w: int, h: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel indices of a w x h box centred on (cx, cy) (COLMAP: centre = index + 0.5)."""
    xs, ys = np.meshgrid(np.arange(round(cx - w / 2), round(cx + w / 2)), np.arange(round(cy - h / 2), round(cy + h / 2)))
    return xs.ravel(), ys.ravel()


def test_split_depth_gives_overlap_to_the_lowest_box():
    """split_assign "depth": pixels inside two predicted boxes go to the box reaching lower
    in the image (the nearer ship, in front); the far ship is measured on its visible part."""
    # far ship A: 40 x 10 centred (50, 50); near ship B: 40 x 10 centred (70, 53), in front
    ax, ay = _box_pixels(50, 50, 40, 10)
    bx, by = _box_pixels(70, 53, 40, 10)
    pix = set(zip(ax.tolist(), ay.tolist())) | set(zip(bx.tolist(), by.tolist()))
    x, y = (np.array(v, float) + 0.5 for v in zip(*sorted(pix)))
    cx, cy, sw, sh = np.array([50.0, 70.0]), np.array([50.0, 53.0]), np.array([40.0, 40.0]), np.array([10.0, 10.0])
    box = MultiTracker._split_depth(x, y, cx, cy, sw, sh, 9)  # with the reported box (centre "box")
    assert box.shape == (2, 9) and np.isnan(box[:, 4]).all()
    # B owns its whole box; A's visible pixels (left part and the strip above B) span its box
    np.testing.assert_allclose(box[1, 5:7], [70.0, 53.0], atol=0.51)
    np.testing.assert_allclose(box[0, 5:7], [50.0, 50.0], atol=0.51)
    np.testing.assert_allclose(box[:, 7:9], [[40, 10], [40, 10]])
    np.testing.assert_allclose(box[:, 2:4], [[40, 10], [40, 10]])
    # centroids: B's within a pixel (the one-pixel margin takes a rim of A), A's pulled to its left part
    mom = MultiTracker._split_depth(x, y, cx, cy, sw, sh, 4)
    np.testing.assert_allclose(box[:, :4], mom)
    np.testing.assert_allclose(mom[1, :2], [70.0, 53.0], atol=1.0)
    assert mom[0, 0] < 45
    # the order of the members does not matter
    rev = MultiTracker._split_depth(x, y, cx[::-1], cy[::-1], sw, sh, 4)
    np.testing.assert_allclose(rev[::-1], mom)
    # a member without a pixel: no measurement
    assert MultiTracker._split_depth(x, y, np.array([50.0, 500.0]), cy, sw, sh, 4) is None


def _ships_cross(tracker: MultiTracker, merged_frames: range, speed: float = 1.0, n: int = 80) -> None:
    """Ships A (far, 30 x 8, y 50, moving right at `speed` px/frame from x 40) and B (near,
    30 x 8, y 54, moving left from x 120): detected apart, but as one blob (their union) in
    `merged_frames`. Detections with the reported box (Detector.detect columns with centre
    "box"; a uniform box, so centroid = box middle)."""
    for f in range(n):
        xa, xb = 40.0 + speed * f, 120.0 - speed * f
        (ax, ay), (bx, by) = _box_pixels(xa, 50, 30, 8), _box_pixels(xb, 54, 30, 8)
        if f in merged_frames:
            pix = sorted(set(zip(ax.tolist(), ay.tolist())) | set(zip(bx.tolist(), by.tolist())))
            px, py = (np.array(v) for v in zip(*pix))
            x0, x1, y0, y1 = px.min(), px.max() + 1, py.min(), py.max() + 1
            dets = np.array([[(x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0, 100]])
            row = np.zeros(len(px), int)
        else:
            dets = np.array([[xa, 50, 30, 8, 100], [xb, 54, 30, 8, 100]])
            row, px, py = np.r_[np.zeros(len(ax), int), np.ones(len(bx), int)], np.r_[ax, bx], np.r_[ay, by]
        tracker.step(f, np.column_stack([dets, dets[:, :4]]), (row, px, py))


def test_split_depth_keeps_crossing_ships_apart():
    """Two wide objects crossing one in front of the other: with the depth split each keeps
    its identity and is reported at the middle of its visible extent (centre "box"; the
    Kalman state follows the centroid, so the hidden ship's state is pulled to its visible
    part)."""
    conf = dict(split_area_ratio=1.2, split_min_aspect=0, split_assign="depth", centre="box")
    mt = MultiTracker(TrackerConf(**conf))
    _ships_cross(mt, range(20, 60))
    t = mt.finish()
    assert t.track_id.nunique() == 2
    a_id = t[t.frame == 5].sort_values("x").track_id.iloc[0]
    a = t[t.track_id == a_id].set_index("frame")
    b = t[t.track_id != a_id].set_index("frame")
    assert a.index.max() == 79 and b.index.max() == 79
    merged = np.arange(20, 60)
    # B (in front) exact; A on its visible extent (its full box while the strip above B
    # shows its full width; the strip alone where B hides all of A's bottom rows)
    err_b = np.hypot(b.loc[merged, "x"] - (120.0 - merged), b.loc[merged, "y"] - 54.0)
    err_a = np.abs(a.loc[merged, "x"] - (40.0 + merged))
    assert np.median(err_b) <= 0.5 and err_b.max() <= 1.6
    assert np.median(err_a) <= 0.5 and err_a.max() <= 3.1
    with pytest.raises(ValueError, match="split_assign"):
        TrackerConf(split_assign="nearest")


def test_crossing_discs_keep_identity(tmp_path):
    p = tmp_path / "cross.mp4"
    objs = [
        {"p0": (20.0, 40.0), "v": (2.5, 1.0), "r": 6, "colour": 250, "frames": (0, 79)},
        {"p0": (220.0, 40.0), "v": (-2.5, 1.0), "r": 6, "colour": 20, "frames": (0, 79)},
    ]
    gt = make_video(p, objects=objs)
    tracks, _ = track_video(p, FAST, progress=False)
    m = evaluate(tracks, gt, 20.0)
    assert m["recall"] == 1.0
    assert m["id_switches_per_gt"] < 0.2 * 2 + 1e-9  # at most one swap on the merge
