"""Tests of webcam3d.tracking.video: track_video on small synthetic videos (accuracy, frame
subsampling, bad inputs, the initial background) and the rule entry main."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from webcam3d import io
from webcam3d.evaluation.tracking import EvalConf, evaluate, match_frames, meets_targets
from webcam3d.report import tracks_figure
from webcam3d.schemas import TRACKS
from webcam3d.tracking import TrackerConf, make_conf, track_video
from webcam3d.tracking import main as tracking_main

from .helpers import FAST, make_video

REPO = Path(__file__).resolve().parents[3]
# shared/ sits beside the repository (CI, /work/main); a git worktree is one level deeper
REAL = next(
    (p / "shared" / "data" / "real" for p in (REPO.parent, REPO.parent.parent) if (p / "shared" / "data" / "real").is_dir()),
    REPO.parent / "shared" / "data" / "real",
)


def main(conf, source, output_tracks, output_info, output_png, **kw):
    """The tracking rule (workflow/scripts/track.py): webcam3d.tracking.main, then the tracks figure."""
    tracks_figure.main(*tracking_main(conf, source, output_tracks, output_info, **kw), output_png)


@pytest.mark.parametrize("method", ["mog2", "knn", "gauss"])
def test_two_discs_accuracy(two_discs, method):
    path, gt = two_discs
    tracks, info = track_video(path, {"method": method} | FAST, progress=False)
    TRACKS.validate(tracks)
    assert info["status"] == "ok", info["reason"]
    assert info["n_tracks"] == 2
    assert info["frames_processed"] == 80
    m = evaluate(tracks, gt, fps=20.0)
    assert m["recall"] == 1.0
    assert m["precision"] >= 0.95
    assert m["median_error_px"] < 1.0
    assert m["id_switches"] == 0
    assert all(meets_targets(m | {"fps_ratio": 1.0}).values())
    # centres in COLMAP convention: no systematic half-pixel shift
    mm = match_frames(tracks, gt)
    mm = mm[mm.object_id >= 0].merge(gt, on=["object_id", "frame"], suffixes=("", "_gt"))
    assert abs(np.median(mm.x - mm.x_gt)) < 0.3 and abs(np.median(mm.y - mm.y_gt)) < 0.3


def test_fast_objects_are_picked_up(tmp_path):
    p = tmp_path / "fast.mp4"
    objs = [{"p0": (5.0, 60.0), "v": (22.0, 0.5), "r": 6, "colour": 240, "frames": (0, 79)},
            {"p0": (635.0, 120.0), "v": (-9.0, -0.3), "r": 5, "colour": 20, "frames": (0, 79)}]
    gt = make_video(p, objects=objs, size=(640, 160))
    tracks, info = track_video(p, FAST | {"min_duration_s": 0.5}, progress=False)
    m = evaluate(tracks, gt, 20.0, EvalConf(min_visible_s=1.0))
    assert m["n_gt_evaluated"] == 2 and m["recall"] == 1.0 and m["id_switches"] == 0


def test_deterministic(two_discs):
    path, _ = two_discs
    a, _ = track_video(path, FAST, progress=False)
    b, _ = track_video(path, FAST, progress=False)
    pd.testing.assert_frame_equal(a, b)


@pytest.mark.parametrize("threaded", [False, True])
def test_detect_every_second_frame(two_discs, threaded):
    """detect_every=2: measured points on even frames only, odd frames interpolated
    (score 0) on the straight paths; accuracy as at full rate."""
    path, gt = two_discs
    tracks, info = track_video(path, FAST | {"detect_every": 2, "reader_thread": threaded}, progress=False)
    assert info["status"] == "ok" and info["n_tracks"] == 2 and info["frames_processed"] == 80
    assert info["detect_every"] == 2
    measured = tracks[tracks.score > 0]
    assert (measured.frame % 2 == 0).all()
    assert set(tracks[tracks.score == 0].frame % 2) == {1}
    m = evaluate(tracks, gt, fps=20.0)
    assert m["recall"] == 1.0 and m["precision"] >= 0.95 and m["id_switches"] == 0
    assert m["median_error_px"] < 1.0 and m["median_error_bridged_px"] < 1.0
    with pytest.raises(ValueError, match="detect_every"):
        TrackerConf(detect_every=0)


def test_segment_every_second_frame(two_discs):
    """segment_every=2: background subtraction on every second frame only; the frames between
    re-measure the blobs at full resolution, so every frame is measured (score 1) and the
    accuracy is that of full-rate segmentation; the blob of a disc that is gone is dropped."""
    path, gt = two_discs
    full, _ = track_video(path, FAST, progress=False)
    tracks, info = track_video(path, FAST | {"segment_every": 2}, progress=False)
    assert info["status"] == "ok" and info["n_tracks"] == 2 and info["frames_processed"] == 80
    assert set(tracks.frame[tracks.score > 0] % 2) == {0, 1}
    m = evaluate(tracks, gt, fps=20.0)
    assert m["recall"] == 1.0 and m["precision"] >= 0.95 and m["id_switches"] == 0
    assert m["median_error_px"] < 1.0
    both = full.merge(tracks, on=["track_id", "frame"], suffixes=("", "_s"))
    assert len(both) >= 0.95 * len(full)
    assert np.median(np.hypot(both.x - both.x_s, both.y - both.y_s)) < 0.3
    with pytest.raises(ValueError, match="segment_every"):
        TrackerConf(segment_every=0)


def test_unreadable_video(tmp_path):
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"not a video at all")
    for p in (bad, tmp_path / "missing.mp4"):
        tracks, info = track_video(p, FAST, progress=False)
        assert info["status"] == "failed" and str(p) in info["reason"]
        assert tracks.empty and list(tracks.columns) == list(TRACKS.columns)
        TRACKS.validate(tracks)


def test_too_few_frames(tmp_path):
    p = tmp_path / "short.mp4"
    make_video(p, n_frames=4)
    tracks, info = track_video(p, FAST, progress=False)
    assert info["status"] == "failed" and "frames" in info["reason"]
    assert tracks.empty


def test_no_motion(tmp_path):
    p = tmp_path / "static.mp4"
    make_video(p, objects=[], n_frames=40)
    tracks, info = track_video(p, FAST, progress=False)
    assert info["status"] == "failed" and "no moving objects" in info["reason"]
    assert tracks.empty


def test_slow_long_object_is_not_learnt_into_the_background(tmp_path):
    """A long bar crawling at 0.25 px/frame covers each pixel for ~200 frames. With a long
    history the model learns at the constant rate 1/history from the first frame, so the
    bar stays whole (OpenCV's default rate, 1/frames seen, would absorb its interior and
    leave fragments); a short history absorbs it."""
    p = tmp_path / "slow.mp4"
    objs = [{"p0": (60.0, 80.0), "v": (0.25, 0.0), "r": 0, "colour": 230, "frames": (0, 299), "bar": (50, 6)}]
    make_video(p, objects=objs, n_frames=300)
    widths = {}
    for history in (3000, 100):
        tracks, info = track_video(p, FAST | {"history": history, "min_motion_px": 5.0}, progress=False)
        late = tracks[(tracks.frame >= 250) & (tracks.score > 0)]
        widths[history] = float(np.median(late.w)) if len(late) else 0.0
    assert widths[3000] >= 45, widths
    assert widths[100] < 35, widths


def test_background_from_the_whole_video_keeps_a_slow_object_present_at_the_start(tmp_path):
    """A bar crawling at 0.5 px/frame from frame 0 overlaps itself during the warm-up (90
    frames): the warm-up median ("start") holds its middle, which is then missing from its
    detections; the whole video's median ("video": each pixel is covered for a third of the
    video) does not."""
    p = tmp_path / "slow.mp4"
    objs = [{"p0": (40.0, 80.0), "v": (0.5, 0.0), "r": 0, "colour": 230, "frames": (0, 299), "bar": (50, 6)}]
    gt = make_video(p, objects=objs, n_frames=300)
    widths, errors = {}, {}
    for bg in ("start", "video"):
        tracks, info = track_video(p, FAST | {"history": 3000, "min_motion_px": 5.0, "background": bg}, progress=False)
        assert info["initial_background"] == bg
        early = tracks[(tracks.frame >= 40) & (tracks.frame < 120) & (tracks.score > 0)]
        widths[bg] = float(early.groupby("frame").w.max().median()) if len(early) else 0.0
        m = evaluate(tracks, gt, 20.0)
        errors[bg] = (m["recall"], m["precision"], m["median_error_px"])
    assert widths["video"] >= 45 > widths["start"], widths
    assert errors["video"][0] == 1.0 and errors["video"][1] >= 0.95 and errors["video"][2] < 1.5, errors


def test_main_writes_outputs(two_discs, tmp_path):
    path, _ = two_discs
    out = tmp_path / "cams" / "cam0"
    main(FAST, {"video": str(path)}, out / "tracks.parquet", out / "tracks.json", out / "tracks.png", progress=False)
    t = io.read_table(out / "tracks.parquet", TRACKS)
    info = json.loads((out / "tracks.json").read_text())
    assert info["status"] == "ok" and info["n_tracks"] == t.track_id.nunique() == 2
    assert info["conf"]["method"] == "mog2"
    img = cv2.imread(str(out / "tracks.png"))
    assert img.shape == (160, 240, 3)
    # the rule's granted cores replace the threads setting (at most 3); the same tracks
    main(FAST, {"video": str(path)}, out / "t2.parquet", out / "t2.json", out / "t2.png", progress=False, threads=8)
    info2 = json.loads((out / "t2.json").read_text())
    assert info2["threads"] == info2["conf"]["threads"] == 3 and info["threads"] == 1
    pd.testing.assert_frame_equal(io.read_table(out / "t2.parquet", TRACKS), t)


def test_main_failed_video_still_writes_valid_outputs(tmp_path):
    out = tmp_path / "o"
    main(FAST, {"video": str(tmp_path / "nope.mp4")}, out / "t.parquet", out / "t.json", out / "t.png", progress=False)
    assert io.read_table(out / "t.parquet", TRACKS).empty
    assert json.loads((out / "t.json").read_text())["status"] == "failed"
    assert (out / "t.png").is_file()


@pytest.mark.real
def test_supplied_drone_tracks(tmp_path):
    src = REAL / "drone" / "dataset1" / "detections" / "cam0.txt"
    if not src.is_file():
        pytest.skip(f"real data absent: {src} (needs ../shared next to the repo)")
    out = tmp_path / "d"
    main(None, {"tracks": str(src), "width": 1920, "height": 1080, "fps": 30},
         out / "t.parquet", out / "t.json", out / "t.png", progress=False)
    t = io.read_table(out / "t.parquet", TRACKS)
    info = json.loads((out / "t.json").read_text())
    assert info["status"] == "ok" and info["method"] == "supplied" and len(t) > 100
    assert not ((t.x == 0) & (t.y == 0)).any()


def test_supplied_background_is_used_and_checked(two_discs, tmp_path):
    p, gt = two_discs
    from webcam3d.frames import FramesConf, sample_video

    bg = sample_video(str(p), FramesConf(), progress=False)[1]
    conf = FAST | {"background": "video"}
    sampled, _ = track_video(p, conf, progress=False)
    given, info = track_video(p, conf, progress=False, background=bg)
    pd.testing.assert_frame_equal(sampled, given)  # the same median as the frames stage's
    bad, info = track_video(p, conf, progress=False, background=bg[:10])
    assert bad.empty and info["status"] == "failed" and "background is 240x10" in info["reason"]
    with pytest.raises(ValueError, match="background must be start or video"):
        make_conf({"background": "first"})
    # the rule entry reads the frames stage's PNG
    io.write_image(bg, tmp_path / "background.png")
    out = tmp_path / "o"
    main(conf, {"video": str(p)}, out / "t.parquet", out / "t.json", out / "t.png", progress=False,
         background=tmp_path / "background.png")
    pd.testing.assert_frame_equal(io.read_table(out / "t.parquet", TRACKS), given, check_dtype=False)
