"""Tests of webcam3d.tracking.postprocess: linking, grouping, duplicates, filtering, bridging."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from webcam3d.evaluation.tracking import evaluate
from webcam3d.schemas import TRACKS
from webcam3d.tracking import (
    TrackerConf,
    bridge_gaps,
    drop_duplicates,
    filter_tracks,
    link_tracklets,
    post_process,
    track_video,
)

from .helpers import FAST, make_video


def test_bridge_and_filter_units():
    t = pd.DataFrame(
        {"track_id": [5, 5, 5, 9, 9], "frame": [0, 1, 4, 0, 30], "x": [0.0, 1, 4, 50, 50.5],
         "y": [0.0, 0, 0, 50, 50], "w": 3.0, "h": 3.0, "score": 1.0}
    )
    b = bridge_gaps(t[t.track_id == 5])
    assert b.frame.tolist() == [0, 1, 2, 3, 4] and b.score.tolist() == [1, 1, 0, 0, 1]
    assert b.x.tolist() == pytest.approx([0, 1, 2, 3, 4])
    kept, dropped = filter_tracks(t, fps=10.0, conf=TrackerConf(min_duration_s=0.4, min_motion_px=1.0))
    assert dropped == {"short": 0, "stationary": 1}
    assert kept.track_id.unique().tolist() == [0]


def _line(tid, frames, x0, vx, y=50.0, size=10.0):
    f = np.asarray(frames)
    return pd.DataFrame({"track_id": tid, "frame": f, "x": x0 + vx * f, "y": y, "w": size, "h": size, "score": 1.0})


def test_link_tracklets_joins_pieces_of_one_path():
    conf = TrackerConf()
    a = _line(3, range(0, 20), 10.0, 2.0)
    b = _line(8, range(32, 50), 10.0, 2.0)  # same path after a 12-frame gap
    c = _line(9, range(32, 50), 10.0, 2.0, y=90.0)  # another object, 40 px away
    out, n = link_tracklets(pd.concat([a, b, c]), conf)
    assert n == 1
    assert out.groupby("track_id").size().sort_values().tolist() == [18, 38]
    assert set(out[out.y == 50].track_id) == {3}
    # too long a gap: not joined
    far = _line(8, range(20 + conf.link_gap + 5, 80), 10.0, 2.0)
    assert link_tracklets(pd.concat([a, far]), conf)[1] == 0


def test_post_process_is_the_pipeline():
    conf = TrackerConf()
    a = _line(3, range(0, 20), 10.0, 2.0)
    b = _line(8, range(25, 50), 10.0, 2.0)
    short = _line(9, range(0, 5), 10.0, 2.0, y=90.0)
    raw = pd.concat([a, b, short], ignore_index=True)
    out, dropped = post_process(raw, 10.0, conf)
    linked, n = link_tracklets(raw, conf)
    expect = bridge_gaps(filter_tracks(drop_duplicates(linked, conf)[0], 10.0, conf)[0])
    pd.testing.assert_frame_equal(out, expect)
    assert list(out.columns) == list(TRACKS.columns)
    assert dropped["links"] == n == 1 and dropped["short"] == 1
    assert out.track_id.nunique() == 1 and len(out) == 50 and (out.score[20:25] == 0).all()


def test_group_tracks_joins_the_parts_of_one_ship():
    """Hull and superstructure of one ship as two tracks at a constant offset become one track,
    the union of their boxes; a second ship passing close by at another speed stays apart;
    off by default."""
    from webcam3d.tracking import group_tracks

    fps = 20.0
    hull = _line(1, range(0, 100), 100.0, 0.5, y=60.0, size=20.0)  # box x 90..110 + 0.5 f, y 50..70
    top = _line(2, range(10, 90), 118.0, 0.5, y=52.0, size=12.0)  # 2 px right of the hull box
    other = _line(3, range(0, 100), 140.0, 0.2, y=60.0, size=20.0)  # another ship, slower
    tracks = pd.concat([hull, top, other], ignore_index=True)
    assert group_tracks(tracks, fps, TrackerConf())[1] == 0  # group_px 0: off
    out, n = group_tracks(tracks, fps, TrackerConf(group_px=4.0))
    assert n == 1
    assert sorted(out.track_id.unique()) == [1, 3]
    ship = out[out.track_id == 1].set_index("frame")
    assert len(ship) == 100
    f = 50  # union of hull (90..110, 50..70) and top (112..124, 46..58), shifted by 0.5 f
    assert ship.loc[f, "x"] == pytest.approx((90 + 124) / 2 + 0.5 * f)
    assert ship.loc[f, "w"] == pytest.approx(34) and ship.loc[f, "h"] == pytest.approx(24)
    assert ship.loc[5, "w"] == pytest.approx(20)  # before the top appears: the hull alone
    pd.testing.assert_frame_equal(out[out.track_id == 3].reset_index(drop=True),
                                  other.reset_index(drop=True), check_dtype=False)
    # too short a common stretch: not joined
    brief = _line(2, range(10, 25), 118.0, 0.5, y=52.0, size=12.0)
    assert group_tracks(pd.concat([hull, brief], ignore_index=True), fps, TrackerConf(group_px=4.0))[1] == 0


def test_drop_duplicates_keeps_the_longer_track():
    main_t = _line(0, range(0, 40), 10.0, 1.5)
    dup = _line(1, range(5, 30), 11.0, 1.5)  # 1 px beside it
    other = _line(2, range(0, 40), 10.0, 1.5, y=70.0)
    out, n = drop_duplicates(pd.concat([main_t, dup, other]), TrackerConf())
    assert n == 1 and sorted(out.track_id.unique()) == [0, 2]


def test_gap_bridged_through_occluder(tmp_path):
    p = tmp_path / "occ.mp4"
    objs = [{"p0": (15.0, 80.0), "v": (2.5, 0.0), "r": 7, "colour": 240, "frames": (0, 79)}]
    gt = make_video(p, objects=objs, occluder=(110, 50, 145, 110))
    tracks, info = track_video(p, FAST, progress=False)
    assert info["status"] == "ok"
    assert tracks.track_id.nunique() == 1, "the object behind the bar keeps one identity"
    bridged = tracks[tracks.score == 0]
    assert len(bridged) >= 4
    # bridged points lie on the straight path
    assert np.abs(bridged.y - 80).max() < 1.5
    m = evaluate(tracks, gt, 20.0)
    assert m["recall"] == 1.0 and m["id_switches"] == 0


def test_stationary_blob_filtered(tmp_path):
    p = tmp_path / "still.mp4"
    objs = [{"p0": (20.0, 30.0), "v": (2.0, 1.0), "r": 6, "colour": 250, "frames": (0, 79)}]
    make_video(p, objects=objs, static_blob=(180, 120, 8), n_frames=150)
    tracks, info = track_video(p, FAST, progress=False)
    assert info["status"] == "ok"
    assert info["n_tracks"] == 1
    assert info["dropped"]["stationary"] + info["dropped"]["short"] >= 1
    far = np.hypot(tracks.x - 180, tracks.y - 120).groupby(tracks.track_id).max()
    assert (far > 30).all(), "no track sits on the parked disc"
