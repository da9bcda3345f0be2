"""Tests of webcam3d.tracking.detection: blob centres and boxes, re-measuring between
segmentations, the foreground pixels by blob."""

from __future__ import annotations

import numpy as np

from webcam3d.tracking import Detector, TrackerConf, track_video

from .helpers import moving_shape_video, square


def test_centre_is_unbiased_on_a_sharp_rectangle(tmp_path):
    """A sharp 10 x 30 px rectangle (columns x0..x0+9, rows 100..129: centre x0 + 5, 115 in
    pixel-edge coordinates) moving 1 px/frame: the tracked centre has no offset of its own."""
    p = moving_shape_video(tmp_path / "rect.mp4", [(100, 130, 20, 30)], 230, (90, 110), seed=0)
    t, info = track_video(p, {"decode_probe_frames": 0}, progress=False)
    t = t[t.score > 0]
    assert info["status"] == "ok" and len(t) > 100
    assert abs(np.median(t.x - (25 + t.frame))) < 0.1 and abs(np.median(t.y - 115)) < 0.15


def test_centre_box_reports_the_box_middle_and_associates_on_the_centroid(tmp_path):
    """An L-shaped object (a 10 x 30 px bar with a 10 x 8 px foot to its right at the bottom:
    box 20 x 30, its centroid 2.9 px left of and 2.3 px below the box middle; moderate
    contrast on a quiet background, where the codec's ringing stays below the threshold)
    moving 1 px/frame: centre "box" reports the box middle and the box's own w, h; the
    association (centroid) is the same as with centre "moments", so the tracks hold the same
    frames."""
    p = moving_shape_video(tmp_path / "ell.mp4", [(100, 130, 20, 30), (122, 130, 30, 40)], 150, (95, 105), seed=1)
    out = {}
    for centre in ("moments", "box"):
        t, info = track_video(p, {"decode_probe_frames": 0, "centre": centre}, progress=False)
        assert info["status"] == "ok"
        out[centre] = t
    box, mom = out["box"], out["moments"]
    assert box[["track_id", "frame", "score"]].equals(mom[["track_id", "frame", "score"]])
    b = box[box.score > 0]
    assert abs(np.median(b.x - (30 + b.frame))) < 0.1 and abs(np.median(b.y - 115)) < 0.15
    assert np.median(b.w) == 20 and np.median(b.h) == 30
    m = mom[mom.score > 0]
    assert np.median(m.x - (30 + m.frame)) < -2.5 and np.median(m.y - 115) > 2.0


def test_refine_boxes_equals_the_per_blob_extents():
    """Detector._refine_boxes (runs of raster-ordered pixels) gives each blob's bounding box,
    also where blobs interleave within an image row; pixels of no blob (row = len(dets)) and
    blobs not refined are left out."""
    rng = np.random.default_rng(2)
    m = 5
    pts, rows = [], []
    for y0, y1 in ((10, 40), (60, 90)):  # two bands, raster order within each
        lab = rng.integers(0, m + 1, (y1 - y0, 120))  # label m: no blob
        ys, xs = np.nonzero(rng.random(lab.shape) < 0.3)
        pts.append(np.column_stack([xs, ys + y0]))
        rows.append(lab[ys, xs])
    pts, row = np.concatenate(pts).astype(np.int32), np.concatenate(rows)
    good = np.array([True, True, False, True, True])
    dets = np.full((m, 9), np.nan)
    Detector._refine_boxes(dets, good, row, pts)
    for i in range(m):
        if not good[i]:
            assert np.isnan(dets[i, 5:9]).all()
            continue
        x, y = pts[row == i, 0], pts[row == i, 1]
        x0, x1, y0, y1 = x.min(), x.max() + 1, y.min(), y.max() + 1
        np.testing.assert_array_equal(dets[i, 5:9], [(x0 + x1) / 2, (y0 + y1) / 2, x1 - x0, y1 - y0])


def test_segment_every_drops_a_vanished_blob():
    """Between segmentations a blob without full-res foreground in the new frame is dropped,
    not repeated at its old position."""
    from webcam3d.tracking import Detector

    conf = TrackerConf(segment_every=2, warmup_frames=0, open_px=0)
    det = Detector(conf, 160, 120)
    bg = np.full((120, 160), 100, np.uint8)
    det.warmup([bg] * 10)
    img = bg.copy()
    img[40:60, 60:80] = 220
    first = det.detect(img, segment=True)
    assert len(first) == 1 and abs(first[0, 0] - 70) < 1 and abs(first[0, 1] - 50) < 1
    moved = bg.copy()
    moved[40:60, 61:81] = 220  # one pixel to the right: re-measured there
    second = det.detect(moved, segment=False)
    assert len(second) == 1 and abs(second[0, 0] - 71) < 0.5
    assert len(det.detect(bg, segment=False)) == 0


def test_detector_pixels():
    """Detector.pixels() maps the refined pixels to the rows of the returned detections."""
    det = Detector(TrackerConf(), 64, 48)
    assert det.pixels() is None
    ax, ay = square(10.0, 10.0)
    bx, by = square(40.0, 30.0)
    det._fg = (np.r_[np.zeros(len(ax), int), np.full(len(bx), 2)], np.r_[ax, bx], np.r_[ay, by])
    det._returned = np.array([0, 2])  # blob 1 dropped
    row, px, py = det.pixels()
    assert sorted(set(row.tolist())) == [0, 1] and len(row) == len(ax) + len(bx)
    assert (px[row == 1] == bx).all()
