"""Tests of webcam3d.evaluation.tracking: matching conventions, identity switches by kind,
the reference of the visible extent."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from webcam3d.evaluation.tracking import EvalConf, evaluate, match_frames


def test_switch_kinds():
    """Identity switches by kind: a track that ends (fragment), two tracks on one object
    (duplicate), a track that leaves for another object (swap)."""
    frames = np.arange(20)
    gt = pd.DataFrame({"camera": "cam0", "object_id": np.repeat([0, 1], 20), "frame": np.tile(frames, 2),
                       "x": np.r_[frames * 2.0 + 10, frames * 2.0 + 10], "y": np.r_[np.full(20, 20.0), np.full(20, 80.0)]})
    gt = gt.assign(x0=gt.x - 3, x1=gt.x + 3, y0=gt.y - 3, y1=gt.y + 3, visible_fraction=1.0)

    def tr(tid, fr, y):
        return pd.DataFrame({"track_id": tid, "frame": fr, "x": fr * 2.0 + 10, "y": y, "w": 6.0, "h": 6.0, "score": 1.0})

    # object 0: track 0 frames 0-9, track 1 from 10 (fragment); object 1: track 2 then track 3
    # while track 2 jumps to the far corner (swap)
    t2 = tr(2, frames, 80.0)
    t2.loc[t2.frame >= 12, "y"] = 150.0
    tracks = pd.concat([tr(0, frames[:10], 20.0), tr(1, frames[10:], 20.0), t2, tr(3, frames[12:], 80.0)])
    m = evaluate(tracks, gt, fps=5.0)
    assert (m["id_switches_fragment"], m["id_switches_swap"], m["id_switches_duplicate"]) == (1, 1, 0)
    assert m["id_switches"] == 2
    # a duplicate track riding on object 0, closer than track 0 (still within the radius):
    # the match stays with track 0 (CLEAR-MOT continuity), no switch, no flipping
    t0 = tr(0, frames, 20.0)
    t0.loc[t0.frame >= 10, "x"] += 2.5
    dup = tr(4, frames[10:], 20.0)
    m = evaluate(pd.concat([t0, dup]), gt[gt.object_id == 0], fps=5.0)
    assert m["id_switches"] == 0


def test_evaluation_continuity_is_per_object():
    """CLEAR-MOT continuity: an object keeps the track it was last matched to. Track B
    (closest) covers object 0 in frames 0-4 and from 10 on, track A (2 px off) all along:
    A takes over in frames 5-9 (one switch) and keeps the object afterwards although B is
    closer (per-track continuity would give B its old claim back: two switches).
    B's later points are unmatched but on the object; a far track is off any object."""
    frames = np.arange(30)
    gt = pd.DataFrame({"camera": "cam0", "object_id": 0, "frame": frames, "x": frames * 2.0 + 10, "y": 20.0})
    gt = gt.assign(x0=gt.x - 4, x1=gt.x + 4, y0=gt.y - 4, y1=gt.y + 4, visible_fraction=1.0)

    def tr(tid, fr, dy):
        return pd.DataFrame({"track_id": tid, "frame": fr, "x": fr * 2.0 + 10, "y": 20.0 + dy, "w": 8.0, "h": 8.0, "score": 1.0})

    b_frames = np.r_[frames[:5], frames[10:]]
    clutter = tr(2, frames, 0.0).assign(y=300.0)
    tracks = pd.concat([tr(0, frames, 2.0), tr(1, b_frames, 0.5), clutter])
    m = evaluate(tracks, gt, fps=5.0)
    assert m["id_switches"] == 1 and m["id_switches_fragment"] == 0
    mm = match_frames(tracks, gt)
    late = mm[mm.frame >= 10]
    assert (late[late.track_id == 0].object_id == 0).all() and (late[late.track_id == 1].object_id == -1).all()
    assert late[late.track_id == 1].on_object.all() and not mm[mm.track_id == 2].on_object.any()
    n = len(tracks)
    assert m["precision"] == pytest.approx((25 + 5) / n)  # A from frame 5, B in frames 0-4
    assert m["precision_on_object"] == pytest.approx((30 + len(b_frames)) / n)


def test_evaluation_convention():
    gt = pd.DataFrame(
        {"camera": "c", "frame": np.repeat(np.arange(50), 1), "object_id": 0, "x": np.arange(50.0),
         "y": 10.0, "x0": np.arange(50.0) - 5, "y0": 5.0, "x1": np.arange(50.0) + 5, "y1": 15.0,
         "visible_fraction": 1.0}
    )
    tr = pd.DataFrame({"track_id": 0, "frame": np.arange(50), "x": np.arange(50.0) + 1.0, "y": 10.0,
                       "w": 10.0, "h": 10.0, "score": 1.0})
    m = evaluate(tr, gt, fps=20.0)
    assert m["recall"] == 1 and m["precision"] == 1 and m["median_error_px"] == pytest.approx(1.0)
    # identity switch half-way, and a false track far away
    tr2 = tr.assign(track_id=np.where(tr.frame < 25, 0, 1))
    far = tr.assign(track_id=7, y=150.0)
    m2 = evaluate(pd.concat([tr2, far]), gt, fps=20.0)
    assert m2["id_switches"] == 1 and m2["precision"] == pytest.approx(0.5)
    assert m2["track_precision"] == pytest.approx(2 / 3)
    # objects visible < 2 s are not evaluated
    m3 = evaluate(tr, gt, fps=40.0, conf=EvalConf(min_visible_s=2.0))
    assert m3["n_gt_evaluated"] == 0 and np.isnan(m3["recall"])


def test_evaluation_reference_is_the_visible_extent():
    """A ship's reference point (x, y) sits at the waterline, 8 px below the middle of its
    visible box: the default reference (box) scores a tracker that follows the visible
    middle as exact; reference="point" measures against the waterline point instead."""
    f = np.arange(50)
    gt = pd.DataFrame({"camera": "c", "frame": f, "object_id": 0, "x": 100.0 + f, "y": 58.0,
                       "x0": 80.0 + f, "y0": 40.0, "x1": 120.0 + f, "y1": 60.0, "visible_fraction": 1.0})
    tr = pd.DataFrame({"track_id": 0, "frame": f, "x": 100.0 + f, "y": 50.0, "w": 40.0, "h": 20.0, "score": 1.0})
    assert evaluate(tr, gt, fps=20.0)["median_error_px"] == pytest.approx(0.0)
    assert evaluate(tr, gt, 20.0, EvalConf(reference="point"))["median_error_px"] == pytest.approx(8.0)
    with pytest.raises(ValueError, match="reference"):
        EvalConf(reference="middle")
