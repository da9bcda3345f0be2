"""Tests of webcam3d.tracking and webcam3d.evaluation.tracking on small synthetic videos:
moving discs on a textured static background with sensor noise, written as mp4v."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
import pytest

from webcam3d import io
from webcam3d.evaluation.tracking import EvalConf, evaluate, match_frames, meets_targets
from webcam3d.schemas import TRACKS
from webcam3d.tracking import (
    CONFS,
    Detector,
    GaussBackground,
    Stage,
    TrackerConf,
    bridge_gaps,
    drop_duplicates,
    filter_tracks,
    link_tracklets,
    MultiTracker,
    luma_mapping,
    main,
    make_conf,
    median_frames,
    post_process,
    reported,
    track_video,
)

REPO = Path(__file__).resolve().parents[2]
# shared/ sits beside the repository (CI, /work/main); a git worktree is one level deeper
REAL = next(
    (p / "shared" / "data" / "real" for p in (REPO.parent, REPO.parent.parent) if (p / "shared" / "data" / "real").is_dir()),
    REPO.parent / "shared" / "data" / "real",
)


def make_video(
    path: Path,
    *,
    n_frames: int = 80,
    size: tuple[int, int] = (240, 160),
    fps: float = 20.0,
    objects: list[dict] | None = None,
    noise: float = 3.0,
    seed: int = 0,
    occluder: tuple[int, int, int, int] | None = None,
    static_blob: tuple[int, int, int] | None = None,
) -> pd.DataFrame:
    """Write a video of discs moving on a textured background; return ground truth in the
    twins' visibility.parquet layout (camera, frame, object_id, x, y, x0, y0, x1, y1,
    visible_fraction), centres in COLMAP convention (pixel centres at +0.5).

    objects: dicts with p0 (x, y at frame 0), v (px/frame), r (radius px), colour (grey
    level), frames (first, last), optional bar (width, height: a box instead of a disc). occluder: x0, y0, x1, y1 of a static bar drawn over the
    objects. static_blob: x, y, r of a disc that appears two thirds of the way in and stays
    (a parked object)."""
    rng = np.random.default_rng(seed)
    w, h = size
    tex = rng.integers(60, 200, (h // 8 + 1, w // 8 + 1), dtype=np.uint8)
    bg = cv2.resize(tex, (w, h), interpolation=cv2.INTER_CUBIC)
    bg = cv2.GaussianBlur(bg, (5, 5), 1.0)
    if objects is None:
        objects = [
            {"p0": (20.0, 40.0), "v": (2.3, 0.4), "r": 7, "colour": 250, "frames": (0, n_frames - 1)},
            {"p0": (220.0, 120.0), "v": (-2.0, -0.7), "r": 6, "colour": 10, "frames": (5, n_frames - 1)},
        ]
    gt = []
    frames = []
    S = 16  # cv2 shift=4
    for j in range(n_frames):
        img = bg.copy()
        if static_blob is not None and j >= 2 * n_frames // 3:
            cv2.circle(img, (static_blob[0], static_blob[1]), static_blob[2], 255, -1)
        for oid, o in enumerate(objects):
            if not o["frames"][0] <= j <= o["frames"][1]:
                continue
            x = o["p0"][0] + o["v"][0] * j
            y = o["p0"][1] + o["v"][1] * j
            r = o["r"]
            hx, hy = (o["bar"][0] / 2, o["bar"][1] / 2) if "bar" in o else (r, r)
            if not (hx < x < w - hx and hy < y < h - hy):
                continue
            if "bar" in o:  # a box of bar = (width, height) pixels centred on (x, y)
                cv2.rectangle(img, (round((x - hx - 0.5) * S), round((y - hy - 0.5) * S)),
                              (round((x + hx - 0.5) * S), round((y + hy - 0.5) * S)), int(o["colour"]), -1, cv2.LINE_AA, 4)
            else:
                cv2.circle(img, (round((x - 0.5) * S), round((y - 0.5) * S)), r * S, int(o["colour"]), -1, cv2.LINE_AA, 4)
            vis = 1.0
            if occluder is not None:
                ox0, oy0, ox1, oy1 = occluder
                if ox0 - hx < x < ox1 + hx and oy0 - hy < y < oy1 + hy:
                    vis = 0.0
            gt.append((oid, j, x, y, x - hx, y - hy, x + hx, y + hy, vis))
        if occluder is not None:
            cv2.rectangle(img, occluder[:2], (occluder[2] - 1, occluder[3] - 1), 128, -1)
        noisy = np.clip(img + rng.normal(0, noise, img.shape), 0, 255).astype(np.uint8)
        frames.append(cv2.cvtColor(noisy, cv2.COLOR_GRAY2BGR))
    io.write_video(path, frames, fps, size)
    cols = ["object_id", "frame", "x", "y", "x0", "y0", "x1", "y1", "visible_fraction"]
    df = pd.DataFrame(gt, columns=cols)
    df.insert(0, "camera", "cam0")
    return df


FAST = {"warmup_frames": 30, "decode_probe_frames": 0}


@pytest.fixture(scope="module")
def two_discs(tmp_path_factory):
    p = tmp_path_factory.mktemp("v") / "two.mp4"
    gt = make_video(p)
    return p, gt


def _moving_shape_video(path: Path, rects: list[tuple[int, int, int, int]], grey: int, noise: tuple[int, int],
                        seed: int) -> Path:
    """A 320 x 240 video of 150 frames: uniform noise in [noise) on which the rectangles
    (rows y0:y1, columns x0:x1 of frame 0) of grey level `grey` move right by 1 px/frame."""
    bg = np.random.default_rng(seed).integers(*noise, (240, 320)).astype(np.uint8)
    frames = []
    for f in range(150):
        img = bg.copy()
        for y0, y1, x0, x1 in rects:
            img[y0:y1, x0 + f:x1 + f] = grey
        frames.append(cv2.cvtColor(img, cv2.COLOR_GRAY2BGR))
    io.write_video(path, frames, 25.0, (320, 240))
    return path


def test_centre_is_unbiased_on_a_sharp_rectangle(tmp_path):
    """A sharp 10 x 30 px rectangle (columns x0..x0+9, rows 100..129: centre x0 + 5, 115 in
    pixel-edge coordinates) moving 1 px/frame: the tracked centre has no offset of its own
    (session 8: the twins' pedestrians show dy +0.5-1.0 px against their GT box, this is the
    tracker's share)."""
    p = _moving_shape_video(tmp_path / "rect.mp4", [(100, 130, 20, 30)], 230, (90, 110), seed=0)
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
    p = _moving_shape_video(tmp_path / "ell.mp4", [(100, 130, 20, 30), (122, 130, 30, 40)], 150, (95, 105), seed=1)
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


# ---------------------------------------------------------------- conf
def test_presets_and_conf():
    assert set(CONFS) == {"mog2", "knn", "gauss", "csrt"}
    assert make_conf("knn").method == "knn"
    assert make_conf({"preset": "csrt", "max_gap": 3}).max_gap == 3
    assert make_conf({"method": "csrt"}).min_area == CONFS["csrt"]["min_area"]
    assert make_conf(None) == TrackerConf()
    with pytest.raises(ValueError, match="unknown tracking options"):
        make_conf({"bogus": 1})
    with pytest.raises(ValueError, match="unknown tracking preset"):
        make_conf("yolo")
    with pytest.raises(ValueError, match="scale"):
        TrackerConf(scale=0)
    with pytest.raises(Exception):
        TrackerConf().scale = 0.5  # frozen


# ---------------------------------------------------------------- accuracy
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


def test_gauss_background_model():
    """GaussBackground: noise stays background, a contrasting patch is foreground, the mask
    has OpenCV's layout, a passing object leaves (almost) no trace in the mean."""
    rng = np.random.default_rng(1)
    bg = rng.integers(40, 200, (60, 80)).astype(np.uint8)
    model = GaussBackground(16.0)
    noisy = [np.clip(bg + rng.normal(0, 2, bg.shape), 0, 255).astype(np.uint8) for _ in range(60)]
    for f in noisy:
        model.apply(f, learningRate=0.05)
    mask = model.apply(noisy[0], learningRate=0.0)
    assert mask.dtype == np.uint8 and mask.shape == bg.shape and set(np.unique(mask)) <= {0, 255}
    assert (mask > 0).mean() < 0.01
    obj = noisy[1].copy()
    obj[20:30, 30:40] = 255 - obj[20:30, 30:40] // 4
    for _ in range(20):  # an object sitting for 20 frames
        m = model.apply(obj, learningRate=0.002)
    assert (m[20:30, 30:40] > 0).mean() > 0.95 and (m > 0).sum() < 1.2 * 100
    after = model.apply(noisy[2], learningRate=0.002)
    assert (after[20:30, 30:40] > 0).mean() < 0.05, "no trail once the object has gone"


def test_median_frames_equals_numpy():
    """The warm-up median: element n // 2 of each pixel's sorted values, for any n,
    the inputs untouched."""
    rng = np.random.default_rng(2)
    for n in range(1, 12):
        frames = [rng.integers(0, 256, (7, 9), dtype=np.uint8) for _ in range(n)]
        copies = [f.copy() for f in frames]
        ref = np.partition(np.stack(frames, axis=-1), n // 2, axis=-1)[..., n // 2]
        assert np.array_equal(median_frames(frames), ref), n
        assert all(np.array_equal(f, c) for f, c in zip(frames, copies))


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
    closer (per-track continuity, before session 5, gave B its old claim back: two switches).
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


def test_fast_objects_are_picked_up(tmp_path):
    p = tmp_path / "fast.mp4"
    objs = [{"p0": (5.0, 60.0), "v": (22.0, 0.5), "r": 6, "colour": 240, "frames": (0, 79)},
            {"p0": (635.0, 120.0), "v": (-9.0, -0.3), "r": 5, "colour": 20, "frames": (0, 79)}]
    gt = make_video(p, objects=objs, size=(640, 160))
    tracks, info = track_video(p, FAST | {"min_duration_s": 0.5}, progress=False)
    m = evaluate(tracks, gt, 20.0, EvalConf(min_visible_s=1.0))
    assert m["n_gt_evaluated"] == 2 and m["recall"] == 1.0 and m["id_switches"] == 0


def test_csrt_tracks_large_slow_object(tmp_path):
    p = tmp_path / "ship.mp4"
    objs = [{"p0": (40.0, 80.0), "v": (1.2, 0.0), "r": 14, "colour": 230, "frames": (0, 79)}]
    gt = make_video(p, objects=objs)
    tracks, info = track_video(p, {"preset": "csrt"} | FAST, progress=False)
    assert info["status"] == "ok", info["reason"]
    m = evaluate(tracks, gt, 20.0)
    assert m["recall"] == 1.0 and m["precision"] >= 0.9
    assert m["median_error_px"] < 3.0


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


def test_throughput_info(two_discs):
    path, _ = two_discs
    _, info = track_video(path, {"warmup_frames": 30, "decode_probe_frames": 80}, progress=False)
    assert info["decode_fps"] > 0 and info["fps"] > 0
    assert info["fps_ratio"] == pytest.approx(info["fps"] / info["decode_fps"])
    assert info["seconds"] > 0


@pytest.mark.parametrize("extra", [{}, {"segment_every": 2}, {"detect_every": 2}, {"refine": False}])
@pytest.mark.parametrize("threads", [2, 3])
def test_threads_give_identical_tracks(two_discs, threads, extra):
    """The pipelined loop (decoding and segmentation in worker threads) gives exactly the
    single-thread tracks; info reports the threads used and each thread's CPU time."""
    path, _ = two_discs
    one, info1 = track_video(path, FAST | extra, progress=False)
    many, info = track_video(path, FAST | extra | {"threads": threads}, progress=False)
    assert info1["status"] == info["status"] == "ok" and len(one)
    pd.testing.assert_frame_equal(one, many)
    assert info1["threads"] == 1 and info["threads"] == threads and info["segment_ahead"]
    assert info["decode_ahead"] == (threads == 3)
    assert len(info["thread_cpu_seconds"]) == threads and all(t >= 0 for t in info["thread_cpu_seconds"])
    assert len(info1["thread_cpu_seconds"]) == 1
    # the worker segments exactly the frames the single thread segments
    n_proc = 80 // extra.get("detect_every", 1)
    expect = n_proc // extra.get("segment_every", 1)
    assert info1["n_segmented"] == info["n_segmented"] == expect


def test_threads_capped_and_checked(two_discs):
    path, _ = two_discs
    _, info = track_video(path, FAST | {"threads": 3}, progress=False, max_threads=1)
    assert info["threads"] == 1 and not info["segment_ahead"] and not info["decode_ahead"]
    _, info = track_video(path, FAST | {"threads": 3, "decode_probe_frames": 50}, progress=False, max_threads=2)
    assert info["threads"] == 2 and info["probe_frames"] == 50 and info["probe_decode_threads"] >= 1
    assert info["busiest_thread_ratio"] > 0
    for bad in (0, 4):
        with pytest.raises(ValueError, match="threads"):
            TrackerConf(threads=bad)


def test_stage_order_errors_pause_and_close():
    """Stage yields fn(item) in order; an exception in the worker reaches the consumer;
    holding its lock stops the worker; close() ends the thread early."""
    assert list(Stage(range(50), lambda x: x * x, depth=3)) == [x * x for x in range(50)]
    assert list(Stage(iter(range(5)))) == list(range(5))

    def boom(x):
        if x == 7:
            raise RuntimeError("bad frame 7")
        return x

    got = []
    with pytest.raises(RuntimeError, match="bad frame 7"):
        for x in Stage(range(20), boom):
            got.append(x)
    assert got == list(range(7))
    done = []
    st = Stage(range(1000), lambda x: done.append(x) or x, depth=2)
    assert next(st) == 0
    with st.lock:
        n = len(done)
        import time

        time.sleep(0.05)
        assert len(done) == n  # paused
    st.close()
    assert not st.thread.is_alive() and len(done) < 1000


def test_failures_with_threads(tmp_path):
    """Too few frames and no motion give the same failed, empty results with threads."""
    p = tmp_path / "short.mp4"
    make_video(p, n_frames=4)
    tracks, info = track_video(p, FAST | {"threads": 3}, progress=False)
    assert info["status"] == "failed" and "frames" in info["reason"] and tracks.empty
    p = tmp_path / "static.mp4"
    make_video(p, objects=[], n_frames=40)
    tracks, info = track_video(p, FAST | {"threads": 2}, progress=False)
    assert info["status"] == "failed" and "no moving objects" in info["reason"] and tracks.empty
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"not a video at all")
    tracks, info = track_video(bad, FAST | {"threads": 3}, progress=False)
    assert info["status"] == "failed" and str(bad) in info["reason"] and tracks.empty


# ---------------------------------------------------------------- bad inputs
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


# ---------------------------------------------------------------- post-processing helpers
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


def _square(cx: float, cy: float, r: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Pixel indices of a 2r x 2r square centred on (cx, cy) (COLMAP: centre = index + 0.5)."""
    xs, ys = np.meshgrid(np.arange(int(cx) - r, int(cx) + r), np.arange(int(cy) - r, int(cy) + r))
    return xs.ravel(), ys.ravel()


def _walk_together(tracker: MultiTracker) -> None:
    """Objects A and B (8 x 8 px) side by side moving right; B closes in from 20 px to 10 px
    (frames 0-9), then for frames 10-19 they are one blob (box 18 x 8 around both), then part."""
    for f in range(30):
        xa = 20.0 + 2 * f
        off = 20.0 - f if f < 10 else (10.0 if f < 20 else 10.0 + (f - 19))
        (ax, ay), (bx, by) = _square(xa, 50.0), _square(xa + off, 50.0)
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
    its identity and is reported at the middle of its visible extent (centre "box"). (Since
    the Kalman state follows the centroid, also for centre "box", the hidden ship's state is
    pulled to its visible part: it is on par with the k-means split here (median 0.50 vs
    0.47 px), where it was exact while the state followed the box middle.)"""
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


def test_detector_pixels():
    """Detector.pixels() maps the refined pixels to the rows of the returned detections."""
    det = Detector(TrackerConf(), 64, 48)
    assert det.pixels() is None
    ax, ay = _square(10.0, 10.0)
    bx, by = _square(40.0, 30.0)
    det._fg = (np.r_[np.zeros(len(ax), int), np.full(len(bx), 2)], np.r_[ax, bx], np.r_[ay, by])
    det._returned = np.array([0, 2])  # blob 1 dropped
    row, px, py = det.pixels()
    assert sorted(set(row.tolist())) == [0, 1] and len(row) == len(ax) + len(bx)
    assert (px[row == 1] == bx).all()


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


def test_luma_mapping_and_auto_opening(two_discs):
    path, _ = two_discs
    m = luma_mapping(path)
    assert m is not None and 0.8 < m[0] < 1.4  # mp4v: limited-range luma
    _, info = track_video(path, FAST, progress=False)
    assert info["decoded_as"] == "luma" and info["open_px_used"] in (0, 1)
    _, info_bgr = track_video(path, FAST | {"decode_gray": False}, progress=False)
    assert info_bgr["decoded_as"] == "bgr" and info_bgr["n_tracks"] == info["n_tracks"]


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


# ---------------------------------------------------------------- entry point and supplied tracks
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


def test_config_schema_lists_every_option():
    import yaml
    from dataclasses import fields

    schema = yaml.safe_load((REPO / "workflow/schemas/config.schema.yaml").read_text())
    keys = set(schema["definitions"]["tracking"]["properties"])
    assert keys == {f.name for f in fields(TrackerConf)} | {"preset"}


def test_slow_long_object_is_not_learnt_into_the_background(tmp_path):
    """A long bar crawling at 0.25 px/frame covers each pixel for ~200 frames. With a long
    history the model learns at the constant rate 1/history from the first frame, so the
    bar stays whole (OpenCV's default rate, 1/frames seen, absorbed its interior within the
    first few hundred frames and left fragments); a short history absorbs it."""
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
