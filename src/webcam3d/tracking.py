"""Per-camera tracking of moving objects into 2D trajectories.

Default tracker (presets "mog2", "knn"), per frame:
1. decode (the luma plane straight from FFmpeg when it is one, else BGR -> grey);
2. background subtraction (OpenCV MOG2 or KNN, learning at the constant rate 1 / history)
   on the frame downscaled by `scale`, after a warm-up on median-cleaned copies of the first
   frames, which are decoded once and then tracked (slow objects are not learnt as background);
3. morphology (vertical-only closing joins a person's stacked parts but not neighbours;
   opening only where the warm-up shows speckle noise) and connected components -> blobs
   (statistics from the foreground pixels only);
4. each blob's centre and box refined at full resolution against a slowly updated
   full-resolution background (one vectorised pass over the full-res foreground pixels of
   the row bands that hold blobs);
5. association: constant-velocity Kalman filters, Hungarian assignment
   (scipy.optimize.linear_sum_assignment) on distance plus a grey-level appearance term,
   gated by the innovation; births confirmed after `min_hits`; deaths after `max_gap`
   missed frames; a blob holding two tracks' predictions (a merge) updates neither.
With detect_every = k > 1 only every k-th frame is processed (the others are grabbed, not
retrieved); the tracker steps in units of k frames. With segment_every = m > 1 steps 2-3
run on every m-th processed frame only; the processed frames between re-measure the last
segmentation's blobs at full resolution (step 4 in the blobs' grown label regions; a blob
without foreground there is dropped), so every processed frame is still measured (score 1)
at a lower cost (timesq, m = 3: about 25 % less CPU per frame); meant for objects slower than
one low-res pixel per segmentation interval.
One OpenCV thread and one FFmpeg decoding thread; with threads = 2 (3) decoding and the
low-res segmentation (steps 1-3 up to the connected components) run ahead in one (two)
worker threads: OpenCV releases the GIL, the tracks are identical.
After the last frame: track pieces are joined across gaps (constant-velocity
extrapolation from full-size anchors), optionally the part tracks of one rigid object
(a ship's hull and superstructure at a constant offset, group_px > 0) joined into the
union of their boxes, duplicate tracks dropped, stationary and too-short tracks dropped,
gaps bridged by linear interpolation (score 0).

Second tracker (preset "csrt"): OpenCV's CSRT correlation tracker, one per object,
initialised from the same background-subtraction detections; meant for large slow objects
(ships) that a blob detector splits or loses when they stop contrasting with the background.

Output: a TRACKS table (webcam3d.schemas.TRACKS): track_id, frame (0-based video frame
index), x, y (object centre, distorted pixels, COLMAP convention: the centre of the top-left
pixel is (0.5, 0.5)), w, h (box size, pixels), score (1 = measured, 0 = bridged gap).
Throughput (info["fps"]) counts everything but the decode-only probe, which runs in chunks
interleaved with the tracking so that info["fps_ratio"] compares like with like.
"""

from __future__ import annotations

import itertools
import logging
import queue
import threading
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment

from webcam3d import io
from webcam3d.schemas import TRACKS

log = logging.getLogger(__name__)


@dataclass(frozen=True, kw_only=True)
class TrackerConf:
    """Tracker options. Pixel quantities are full-resolution pixels; times in seconds."""

    method: str = "mog2"
    """Detector/tracker: "mog2", "knn" or "gauss" (background subtraction: OpenCV MOG2 or KNN,
    or GaussBackground, a single running Gaussian per pixel at a tenth of MOG2's cost; then
    Kalman/Hungarian association) or "csrt"."""
    scale: float = 0.25
    """Background subtraction runs on frames resized by this factor (speed; centres are
    refined at full resolution when `refine` is set)."""
    downscale: str = "linear"
    """Interpolation of the downscaling: "area" (averages, least noise, slowest), "linear",
    "nearest" (fastest, full-res noise)."""
    history: int = 500
    """Frames of history of the background model: it learns at the constant rate 1 / history
    (an object covering a pixel for more than about history / 10 frames starts to fade into
    the background)."""
    var_threshold: float = 16.0
    """MOG2 squared Mahalanobis threshold (KNN: `dist2_threshold` below)."""
    dist2_threshold: float = 400.0
    """KNN squared distance threshold."""
    gauss_fg_rate: float = 0.1
    """gauss: learning rate of foreground pixels' mean as a fraction of the background rate."""
    n_mixtures: int = 3
    """MOG2 Gaussians per pixel."""
    detect_shadows: bool = False
    """Let MOG2/KNN mark shadows (then removed from the foreground); slower."""
    warmup_frames: int = 60
    """Frames (every third of the first 3 x this many) used to learn the background first."""
    background: str = "start"
    """Initial background: "start" (temporal median of the warm-up frames) or "video" (temporal
    median of frames sampled evenly over the whole video: the frames stage's background.png,
    passed to track_video; computed there when not given). With "start" a slow object
    present during the warm-up (a ship crossing the view in minutes) is learnt as
    background and later found only in parts; "video" needs each pixel free for over
    half of the video."""
    open_px: int = -1
    """Morphological opening radius on the low-res mask (removes noise specks and satellite
    fragments; at scale 0.25 radius 1 also removes objects under ~12 px); 0 = off; -1 = auto:
    radius 1 when specks dominate the foreground of the warm-up frames (more than
    `speck_fraction` of the blobs have at most 2 low-res pixels), else off."""
    speck_fraction: float = 0.5
    """Auto opening: fraction of tiny blobs above which the mask is opened."""
    close_px: int = 0
    """Morphological closing radius on the low-res mask (joins fragments); 0 = off."""
    close_vertical_px: int = 1
    """Vertical-only closing radius on the low-res mask: joins the stacked parts of upright
    objects (a person's top and legs) without joining side-by-side neighbours; 0 = off."""
    close_horizontal_px: int = 0
    """Horizontal-only closing radius on the low-res mask: joins the parts of long, low
    objects (a ship's bow, superstructure and stern); 0 = off."""
    min_area: float = 12.0
    """Smallest blob area, full-res pixels."""
    max_area_fraction: float = 0.25
    """Largest blob area as a fraction of the image (bigger = lighting change, ignored)."""
    refine: bool = True
    """Refine each blob's centre and box at full resolution (difference to background)."""
    centre: str = "moments"
    """Reported object centre: "moments" (centroid of the refined foreground) or "box" (middle
    of its full-res bounding box, with the box's own w, h: the middle of the visible extent,
    not pulled towards the high-contrast parts; its edges are noisier). Association and the
    Kalman filter always follow the centroid (box middles as measurements raised the identity
    switches on croatia and the ship twins: docs/benchmarks/tracking_twins.txt)."""
    refine_sigma: float = 4.0
    """Full-res refinement threshold in robust noise sigmas of the background difference."""
    refine_min_diff: float = 10.0
    """Lower bound of the refinement threshold, grey levels."""
    bg_update_every: int = 25
    """Update the full-res background every this many frames (masked running average)."""
    bg_alpha: float = 0.12
    """Running-average rate of the full-res background update."""
    gate_px: float = 20.0
    """Largest distance between a track's prediction and a detection it may take."""
    birth_gate_px: float = 35.0
    """Gate of tracks not yet confirmed (unknown velocity), pixels."""
    gate_sigma: float = 3.0
    """Gate in sigmas of the Kalman innovation (clipped to [min_gate_px, gate_px])."""
    min_gate_px: float = 6.0
    """Smallest gate radius."""
    process_noise: float = 0.3
    """Kalman acceleration noise, px / frame^2."""
    measurement_noise: float = 1.0
    """Kalman measurement noise, px."""
    appearance_weight: float = 0.3
    """Association cost per grey level of difference between a detection's mean foreground
    grey and the track's running mean, added to the distance (px); 0 = position only."""
    split_area_ratio: float = 0.0
    """A merged blob (holding two or more confirmed tracks' predictions) whose box area is at
    least this many times the largest member's typical box is split: its full-res foreground
    pixels go to the nearest member (k-means seeded at the predictions), each member measured
    at its part's centroid. Smaller merged blobs (or 0 = off) update none of them (coasting).
    Only for upright members (split_min_aspect)."""
    split_min_aspect: float = 2.0
    """Split: only blobs whose members are all upright (typical box height at least this many
    times the width: people; a car's or ship's part tracks, which the split would keep alive
    as second tracks on one object, are wide); 0 = any shape."""
    split_assign: str = "kmeans"
    """Split: how a merged blob's pixels are shared out: "kmeans" (nearest member in units of
    its typical box size, seeded at the predictions, three k-means rounds) or "depth" (the
    members' predicted boxes, typical size at the prediction: a pixel inside several boxes
    goes to the one whose box reaches lowest in the image, i.e. the nearest object on a
    ground or water plane, which hides the others; a pixel inside none to the nearest in
    box units; no iterations; for ships overlapping in a band near the horizon)."""
    merge_rule: str = "unclaimed"
    """When a detection counts as a merged blob (its tracks coast, or share it out with
    split_area_ratio): "inside" (its box holds the predictions of two or more confirmed
    tracks) or "unclaimed" (the same, but a prediction inside two boxes belongs only to the
    one that the assignment without merges gives it: an object half hidden behind another
    one but detected on its own keeps its detection)."""
    split_r_scale: float = 9.0
    """Split: the parts' measurement noise, times measurement_noise (a part's centroid is a
    rough measurement: the pixels of overlapping objects are shared out by distance)."""
    min_hits: int = 3
    """Detections a new track needs before it is confirmed."""
    detect_every: int = 1
    """Detect and associate on every this many-th frame only (the others are decoded but not
    processed; their positions are interpolated like bridged gaps, score 0). 1 = every frame.
    Cuts the per-frame cost roughly by this factor, at the price of temporal resolution."""
    segment_every: int = 1
    """Segment (background subtraction, morphology, connected components) only every this
    many-th processed frame; the processed frames between re-measure the last segmentation's
    blobs at full resolution (positions measured on every processed frame, score 1; blob
    membership, boxes and births carried over). Sound for objects that move less than one
    low-res pixel (1 / scale full-res pixels) per frame. Needs `refine`. 1 = every frame."""
    max_gap: int = 10
    """Missed frames a confirmed track survives (coasting); such gaps are bridged."""
    link_gap: int = 30
    """Track pieces separated by up to this many frames may be joined (0 = off)."""
    link_px: float = 6.0
    """Joining tolerance at a one-frame gap, pixels (constant-velocity extrapolation)."""
    link_px_per_frame: float = 0.5
    """Joining tolerance growth per frame of gap, pixels."""
    group_px: float = 0.0
    """Join tracks that are parts of one rigid object (a ship's hull and superstructure as
    separate blobs): two tracks whose boxes lie within this many pixels of each other and
    keep a constant offset over their common frames become one track, the union of their
    boxes (0 = off). Objects travelling side by side at one speed would be joined too, so
    it is meant for sparse large objects (ships), not crowds."""
    group_tol_px: float = 3.0
    """Grouping: largest change of the offset between the two tracks (90th percentile of the
    distance to its median over the common frames), pixels."""
    group_min_s: float = 1.0
    """Grouping: shortest time two tracks must share, seconds."""
    group_min_overlap: float = 0.5
    """Grouping: the shared frames must cover at least this fraction of the shorter track."""
    dup_px: float = 4.0
    """A track within this distance of a longer one over most of its frames is a duplicate."""
    dup_fraction: float = 0.7
    """Fraction of a track's frames that must be close to a longer track to drop it."""
    min_duration_s: float = 1.0
    """Tracks shorter than this are dropped."""
    min_motion_px: float = 10.0
    """Tracks whose centre never moves further than this from its median are dropped."""
    csrt_detect_every: int = 5
    """CSRT: run the detector every this many frames to start and check trackers."""
    csrt_min_area: float = 200.0
    """CSRT: smallest blob area that starts a tracker, full-res pixels."""
    csrt_max_unsupported: int = 3
    """CSRT: detection rounds without a supporting blob after which a tracker stops."""
    csrt_max_trackers: int = 20
    """CSRT: most simultaneous trackers (they are slow)."""
    csrt_template_size: int = 100
    """CSRT: template size (OpenCV default 200; smaller is faster)."""
    decode_gray: bool = True
    """Take the decoder's luma plane directly (FFmpeg, planar YUV; checked against the
    BGR frame, falls back to BGR + conversion) instead of decoding to BGR: faster."""
    reader_thread: bool = False
    """Decode in a second thread while the first one tracks (overlaps decode and work)."""
    threads: int = 1
    """Threads of the per-frame pipeline (OpenCV releases the GIL, so stages overlap on
    several cores; tracks are identical for any value): 1 = all in one thread; 2 = a worker
    thread decodes each frame and runs its low-res segmentation (downscale, background
    subtraction, morphology, connected components) while the main thread measures blobs,
    refines and associates the frames before it; 3 = decoding and segmentation in two
    workers. The rule reserves this many cores (capped by Snakemake's --cores). csrt: > 1
    only decodes in a second thread."""
    decode_threads: int = 1
    """FFmpeg decoding threads of the tracker's own capture (0 = FFmpeg's default, one per
    core): the pipeline's own threads (`threads`) use the cores the rule reserves; FFmpeg's frame
    threading on top costs CPU without gaining time."""
    min_frames: int = 10
    """Videos with fewer frames are refused (status failed)."""
    cv_threads: int = 1
    """OpenCV worker threads while tracking (0 = OpenCV's default). The rule runs on one
    core, and on these small images extra threads cost more CPU in hand-offs than they save."""
    decode_probe_frames: int = 300
    """Frames decoded without processing, in chunks of 25 interleaved with the tracking, to
    measure the decode-only frame rate under the same load (0 = off)."""

    def __post_init__(self) -> None:
        if self.method not in ("mog2", "knn", "gauss", "csrt"):
            raise ValueError(f"tracking method must be mog2, knn, gauss or csrt, not {self.method!r}")
        if self.centre not in ("box", "moments"):
            raise ValueError(f"tracking centre must be box or moments, not {self.centre!r}")
        if self.downscale not in ("area", "linear", "nearest"):
            raise ValueError(f"tracking downscale must be area, linear or nearest, not {self.downscale!r}")
        if self.segment_every < 1:
            raise ValueError(f"tracking segment_every must be >= 1, not {self.segment_every}")
        if self.detect_every < 1:
            raise ValueError(f"tracking detect_every must be >= 1, not {self.detect_every}")
        if not 1 <= self.threads <= 3:
            raise ValueError(f"tracking threads must be 1, 2 or 3, not {self.threads}")
        if not 0 < self.scale <= 1:
            raise ValueError(f"tracking scale must be in (0, 1], not {self.scale}")
        if self.split_assign not in ("kmeans", "depth"):
            raise ValueError(f"tracking split_assign must be kmeans or depth, not {self.split_assign!r}")
        if self.merge_rule not in ("inside", "unclaimed"):
            raise ValueError(f"tracking merge_rule must be inside or unclaimed, not {self.merge_rule!r}")
        if self.background not in ("start", "video"):
            raise ValueError(f"tracking background must be start or video, not {self.background!r}")


CONFS: dict[str, dict[str, Any]] = {
    "mog2": {"method": "mog2"},
    "knn": {"method": "knn"},
    "gauss": {"method": "gauss"},
    "csrt": {"method": "csrt", "min_area": 200.0, "min_motion_px": 5.0, "close_px": 3},
}
"""Named presets: overrides of the TrackerConf defaults."""


def make_conf(conf: TrackerConf | dict | str | None = None) -> TrackerConf:
    """TrackerConf from a preset name, a dict (optional key `preset`, other keys override
    the preset; `method` alone also picks its preset) or a TrackerConf."""
    if isinstance(conf, TrackerConf):
        return conf
    if conf is None:
        conf = {}
    if isinstance(conf, str):
        conf = {"preset": conf}
    conf = dict(conf)
    preset = conf.pop("preset", None) or conf.get("method", "mog2")
    if preset not in CONFS:
        raise ValueError(f"unknown tracking preset {preset!r} (known: {', '.join(CONFS)})")
    known = {f.name for f in fields(TrackerConf)}
    unknown = sorted(set(conf) - known)
    if unknown:
        raise ValueError(f"unknown tracking options {unknown} (known: {sorted(known)})")
    return TrackerConf(**(CONFS[preset] | conf))


def empty_tracks() -> pd.DataFrame:
    return pd.DataFrame(
        {c: pd.Series(dtype=np.int64 if k == "i" else float) for c, k in TRACKS.columns.items()}
    )


# ---------------------------------------------------------------- detection
class GaussBackground:
    """Per-pixel running Gaussian background (Wren et al. 1997, "Pfinder"): a mean and a
    variance per pixel, a pixel is foreground when its squared difference to the mean exceeds
    var_threshold variances. Background pixels update mean and variance at the learning
    rate, foreground pixels only the mean, at fg_rate x that rate (a passing object barely
    leaves a trace; one that stays is absorbed slowly). Variances are kept in
    [var_min, var_max] as in OpenCV's MOG2, whose apply(image, learningRate) -> mask (uint8,
    255 = foreground) it mimics, at a tenth of its cost (a handful of whole-image OpenCV
    operations on one channel). A single mode: flickering backgrounds (waves, leaves) are
    better served by MOG2."""

    def __init__(self, var_threshold: float = 16.0, *, var_init: float = 15.0, var_min: float = 4.0,
                 var_max: float = 75.0, fg_rate: float = 0.1):
        self.t = float(var_threshold)
        self.var_init, self.var_min, self.var_max = var_init, var_min, var_max
        self.fg_rate = fg_rate
        self.mu: np.ndarray | None = None
        self.tv: np.ndarray | None = None  # var_threshold x variance

    def apply(self, image: np.ndarray, learningRate: float = -1) -> np.ndarray:  # noqa: N803 (OpenCV's name)
        f = image.astype(np.float32)
        if self.mu is None:
            self.mu, self.tv = f, np.full_like(f, self.t * self.var_init)
            return np.zeros(image.shape[:2], np.uint8)
        d = cv2.absdiff(f, self.mu)
        fg = cv2.compare(cv2.multiply(d, d), self.tv, cv2.CMP_GT)  # d^2 > var_threshold x var
        rate = learningRate if learningRate >= 0 else 0.005
        if rate > 0:
            bg = cv2.bitwise_not(fg)
            cv2.accumulateWeighted(f, self.mu, rate, mask=bg)
            cv2.accumulateWeighted(cv2.multiply(d, d, scale=self.t), self.tv, rate, mask=bg)
            if self.fg_rate > 0:
                cv2.accumulateWeighted(f, self.mu, rate * self.fg_rate, mask=fg)
            cv2.max(self.tv, self.t * self.var_min, dst=self.tv)
            cv2.min(self.tv, self.t * self.var_max, dst=self.tv)
        return fg


def median_frames(frames: list[np.ndarray]) -> np.ndarray:
    """Per-pixel median of a few frames (element n // 2 of the sorted n values, as
    np.partition gives it): an odd-even transposition sort with cv2.min / cv2.max, n rounds
    of whole-image compare-exchanges (n <= ~15; nine 960 x 540 frames: 6 ms, np.partition
    along a stacked axis 50 ms)."""
    p = list(frames)
    n = len(p)
    for r in range(n):
        for i in range(r % 2, n - 1, 2):
            p[i], p[i + 1] = cv2.min(p[i], p[i + 1]), cv2.max(p[i], p[i + 1])
    return p[n // 2]


def _kernel(r: int) -> np.ndarray | None:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)) if r > 0 else None


class Detector:
    """Background subtraction + morphology + blobs. detect(bgr) -> [N x 4] x, y, w, h
    (full-res pixels, centre in COLMAP convention)."""

    def __init__(self, conf: TrackerConf, width: int, height: int):
        self.conf = conf
        self.width, self.height = width, height
        self.small = (max(8, round(width * conf.scale)), max(8, round(height * conf.scale)))
        self.sx = width / self.small[0]
        self.sy = height / self.small[1]
        if conf.method == "gauss":
            self.bs = GaussBackground(conf.var_threshold, fg_rate=conf.gauss_fg_rate)
        elif conf.method == "knn":
            self.bs = cv2.createBackgroundSubtractorKNN(conf.history, conf.dist2_threshold, conf.detect_shadows)
        else:
            self.bs = cv2.createBackgroundSubtractorMOG2(conf.history, conf.var_threshold, conf.detect_shadows)
            self.bs.setNMixtures(conf.n_mixtures)
        self.k_open, self.k_close = _kernel(max(conf.open_px, 0)), _kernel(conf.close_px)
        self.open_px = conf.open_px  # resolved by warmup() when auto (-1)
        self.speck_fraction = float("nan")
        r = conf.close_vertical_px
        self.k_vclose = np.ones((2 * r + 1, 1), np.uint8) if r > 0 else None
        r = conf.close_horizontal_px
        self.k_hclose = np.ones((1, 2 * r + 1), np.uint8) if r > 0 else None
        self._k3 = _kernel(1)
        # full-res column / row -> low-res pixel (flat index parts)
        lw, lh = self.small
        self._col_of = np.minimum((np.arange(width) / self.sx).astype(np.intp), lw - 1)
        self._row_of = np.minimum((np.arange(height) / self.sy).astype(np.intp), lh - 1) * lw
        self.bg: np.ndarray | None = None  # full-res grey background, float32
        self.bg8: np.ndarray | None = None  # the same, uint8
        self.noise = 2.0
        self.thr = max(conf.refine_min_diff, conf.refine_sigma * self.noise)
        self.n = 0  # frames detected
        self.n_seg = 0  # frames segmented (after the warm-up)
        self.max_area = conf.max_area_fraction * width * height
        self.lut: np.ndarray | None = None  # input grey levels -> full-range grey (luma input)
        self.box_centre = conf.centre == "box"
        self.interp = {"area": cv2.INTER_AREA, "linear": cv2.INTER_LINEAR, "nearest": cv2.INTER_NEAREST}[conf.downscale]
        self.gain = 1.0
        self.mapping = (1.0, 0.0)  # grey = a * input + b
        self.mask: np.ndarray | None = None  # low-res foreground of the last segmentation
        self._seg: tuple | None = None  # last segmentation: dets, grown label rows, bands
        self._fg: tuple | None = None  # last refinement's foreground pixels: blob row, x, y
        self.keep_pixels = conf.split_area_ratio > 0  # _fg is needed (blob split)
        self._returned: np.ndarray | None = None  # rows of the refined dets detect() returned (None: all)

    def set_input_mapping(self, a: float, b: float) -> None:
        """Frames come as decoder luma y with grey = a * y + b (limited-range video): the
        background subtractor sees full-range grey; refinement thresholds scale by 1 / a."""
        if abs(a - 1) < 0.02 and abs(b) < 2:
            return
        self.lut = np.clip(np.round(a * np.arange(256) + b), 0, 255).astype(np.uint8)
        self.gain = a
        self.mapping = (a, b)
        self.thr = max(self.conf.refine_min_diff / a, self.conf.refine_sigma * self.noise)

    def _small(self, gray: np.ndarray, full_range: bool = False) -> np.ndarray:
        """Downscaled full-range grey of an input frame (or of a full-range grey frame)."""
        small = cv2.resize(gray, self.small, interpolation=self.interp) if self.conf.scale < 1 else gray
        return small if (self.lut is None or full_range) else cv2.LUT(small, self.lut)

    def warmup(self, grays: list[np.ndarray], background: np.ndarray | None = None) -> None:
        """Learn the background from full-range grey frames (BGR converted) spread over the
        start of the video. The initial full-res background (converted to the input's grey
        levels) is `background` (full-range grey [H x W], e.g. the whole video's temporal
        median) or else the temporal median of (at most 9 of) the frames; all frames,
        downscaled, with pixels far from the downscaled background replaced by it (moving
        objects removed, sensor noise kept), train the background subtractor. Also decides
        the automatic opening from their speckle statistics."""
        if not grays:
            return
        if background is None:
            med = median_frames(grays[:: max(1, -(-len(grays) // 9))])
        else:
            med = background
        a, b = self.mapping
        self._set_bg(med if self.lut is None else (med.astype(np.float32) - b) / a)
        mid = grays[len(grays) // 2]
        d = np.abs(mid[::4, ::4].astype(np.float32) - med[::4, ::4])
        self.noise = max(0.5, 1.4826 * float(np.median(d))) / self.gain
        self.thr = max(self.conf.refine_min_diff / self.gain, self.conf.refine_sigma * self.noise)
        smalls = [self._small(g, full_range=True) for g in grays]
        small_bg = self._small(med, full_range=True)
        thr = self.thr * self.gain
        rate = max(1.0 / len(grays), 0.02)
        for sg in smalls:
            self.bs.apply(np.where(cv2.absdiff(sg, small_bg) > thr, small_bg, sg), learningRate=rate)
        # speckle statistics of the raw warm-up frames against the learnt model
        areas = [
            cv2.connectedComponentsWithStats(self.bs.apply(sg, learningRate=0))[2][1:, cv2.CC_STAT_AREA]
            for sg in smalls[:: max(1, len(smalls) // 20)]
        ]
        areas = np.concatenate(areas) if areas else np.zeros(0)
        self.speck_fraction = float((areas <= 2).mean()) if len(areas) else 0.0
        if self.conf.open_px < 0:
            self.open_px = 1 if self.speck_fraction > self.conf.speck_fraction else 0
            self.k_open = _kernel(self.open_px)

    def _update_noise(self, gray: np.ndarray) -> None:
        """Robust noise sigma of the difference to the background, and the refinement threshold."""
        if self.bg is None:
            return
        d = np.abs(gray[::4, ::4].astype(np.float32) - self.bg[::4, ::4])
        self.noise = max(0.5, 1.4826 * float(np.median(d)))
        self.thr = max(self.conf.refine_min_diff / self.gain, self.conf.refine_sigma * self.noise)

    def _set_bg(self, bg: np.ndarray) -> None:
        self.bg = bg.astype(np.float32)
        self.bg8 = np.clip(self.bg + 0.5, 0, 255).astype(np.uint8)

    def segment(self, gray: np.ndarray, learn: bool = True) -> tuple:
        """The low-resolution segmentation of one frame: OpenCV calls only (they release the
        GIL), touching no state but the background subtractor's, so a worker thread may run
        it ahead of detect() (TrackerConf.threads). Returns (small, mask, n_labels, labels,
        foreground pixels [M x 1 x 2] or None), consumed by detect(seg=...)."""
        c = self.conf
        self.n_seg += 1
        small = self._small(gray)
        # constant rate 1 / history (OpenCV's -1 uses 1 / frames seen, i.e. fast at the start):
        # a slow ship covering a pixel for hundreds of frames must not become background
        every = c.detect_every * (c.segment_every if c.refine else 1)
        mask = self.bs.apply(small, learningRate=min(1.0, every / max(c.history, 1)) if learn else 0)
        if c.detect_shadows:
            mask = cv2.threshold(mask, 200, 255, cv2.THRESH_BINARY)[1]
        if self.k_open is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, self.k_open)
        if self.k_close is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self.k_close)
        if self.k_vclose is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self.k_vclose)
        if self.k_hclose is not None:
            mask = cv2.morphologyEx(mask, cv2.MORPH_CLOSE, self.k_hclose)
        # 16-bit labels where they fit (8-connected components: at most a quarter of the
        # pixels); else 32-bit, as float32 (exact to 2^24) since dilate() takes no int32
        small16 = mask.size <= 4 * 65535
        n, labels = cv2.connectedComponents(mask, connectivity=8, ltype=cv2.CV_16U if small16 else cv2.CV_32S)
        if not small16:
            labels = labels.astype(np.float32)
        pts = cv2.findNonZero(mask) if n > 1 else None
        return small, mask, n, labels, pts

    def detect(self, gray: np.ndarray, learn: bool = True, segment: bool = True, seg: tuple | None = None) -> np.ndarray:
        """Blobs of one frame (full-range grey or decoder luma, full resolution):
        [N x 5] x, y (centroid, full-res px, COLMAP convention), w, h, mean grey; with
        TrackerConf.centre "box" [N x 9], columns 5-8 the reported box (x, y of its middle,
        w, h; reported()).
        segment=False (the frames between segmentations, TrackerConf.segment_every) reuses
        the last frame's low-res segmentation (blobs, their grown label regions) and only
        re-measures each blob at full resolution in this frame; blobs with too little
        full-res foreground there are dropped. Without refinement it always segments.
        seg: this frame's segment(gray, learn), computed ahead (else computed here)."""
        c = self.conf
        self.n += 1
        if self.bg is None:
            self._set_bg(gray)
        self._fg, self._returned = None, None
        if not segment and c.refine and self._seg is not None:
            dets, lab, bands = self._seg
            if not len(dets):
                return dets
            dets = dets.copy()
            good = self._refine(gray, lab, dets, bands)
            self._bg_update(gray, learn)
            self._returned = np.flatnonzero(good)
            return dets[good]
        if seg is None:
            seg = self.segment(gray, learn)
        self.mask = seg[1]
        dets, labels, keep = self._blobs(seg)
        if c.refine and len(dets):
            # grow each blob by one pixel (the higher label wins where two meet); kept as
            # (grown labels, flat; label -> row of dets) and looked up at refined pixels only
            grown = cv2.dilate(labels, self._k3)
            np.copyto(grown, labels, where=labels > 0)
            lab = (grown.reshape(-1), keep)
            bands = self._bands()
            self._seg = (dets.copy(), lab, bands)
            self._refine(gray, lab, dets, bands)
        else:
            self._seg = (dets[:0], None, [])
        self._bg_update(gray, learn)
        return dets

    def pixels(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The last detect()'s full-res foreground pixels by blob: (row of the returned dets,
        x, y) (integer pixel indices; COLMAP centre = index + 0.5), None without refinement."""
        if self._fg is None:
            return None
        row, px, py = self._fg
        if self._returned is not None:
            remap = np.full(int(row.max()) + 1 if len(row) else 1, -1)
            ok = self._returned[self._returned < len(remap)]
            remap[ok] = np.flatnonzero(self._returned < len(remap))
            row = remap[row]
            sel = row >= 0
            row, px, py = row[sel], px[sel], py[sel]
        return row, px, py

    def _bg_update(self, gray: np.ndarray, learn: bool) -> None:
        """Masked running-average update of the full-res background every bg_update_every
        frames (the last segmentation's foreground, dilated, is left out)."""
        c = self.conf
        if learn and c.bg_update_every > 0 and self.n % c.bg_update_every == 0 and self.mask is not None:
            fg = cv2.resize(cv2.dilate(self.mask, _kernel(2)), (self.width, self.height), interpolation=cv2.INTER_NEAREST)
            cv2.accumulateWeighted(gray, self.bg, c.bg_alpha, mask=cv2.bitwise_not(fg))
            self.bg8 = cv2.convertScaleAbs(self.bg)
            if self.n % (10 * c.bg_update_every) == 0:
                self._update_noise(gray)

    def _blobs(self, seg: tuple) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Blobs of a segmentation (segment()): the connected components' statistics computed
        from the foreground pixels only (a few % of the image; cheaper than OpenCV's
        full-image stats pass). Returns dets [N x 5] (x, y, w, h full-res, mean low-res
        grey; centre "box": [N x 9], the low-res box in columns 5-8), the label image and
        keep [n_labels] (label -> row of dets, -1 = dropped by area)."""
        small, _, n, labels, pts = seg
        if n <= 1:
            return np.zeros((0, 9 if self.box_centre else 5)), labels, np.full(max(n, 1), -1)
        pts = pts.reshape(-1, 2)
        px, py = pts[:, 0], pts[:, 1]
        lab = labels[py, px].astype(np.intp)
        order = np.argsort(lab, kind="stable")
        lab, px, py = lab[order], px[order], py[order]
        starts = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
        cnt = np.diff(np.r_[starts, len(lab)])
        x0, x1 = np.minimum.reduceat(px, starts), np.maximum.reduceat(px, starts)
        y0, y1 = np.minimum.reduceat(py, starts), np.maximum.reduceat(py, starts)
        sxm = np.add.reduceat(px.astype(np.float64), starts) / cnt
        sym = np.add.reduceat(py.astype(np.float64), starts) / cnt
        grey = np.add.reduceat(small[py, px].astype(np.float64), starts) / cnt
        area = cnt * (self.sx * self.sy)
        ok = (area >= self.conf.min_area) & (area <= self.max_area)
        keep = np.full(n, -1)
        keep[lab[starts][ok]] = np.arange(int(ok.sum()))
        dets = np.column_stack([
            (sxm[ok] + 0.5) * self.sx, (sym[ok] + 0.5) * self.sy,
            (x1 - x0 + 1)[ok] * self.sx, (y1 - y0 + 1)[ok] * self.sy, grey[ok],
        ])
        if self.box_centre:  # the reported box (reported()), low-res until refined
            mid = np.column_stack([(x0 + x1 + 1)[ok] * self.sx / 2, (y0 + y1 + 1)[ok] * self.sy / 2])
            dets = np.column_stack([dets, mid, dets[:, 2:4]])
        self._lbox = np.column_stack([x0[ok], y0[ok], x1[ok] + 1, y1[ok] + 1])  # low-res, exclusive
        return dets, labels, keep

    def _bands(self) -> list[tuple[int, int, int, int]]:
        """Full-res regions (x0, y0, x1, y1) that hold every blob's box grown by one low-res
        pixel: the boxes' row ranges merged into bands, each band as wide as its boxes."""
        b = self._lbox
        lo = np.maximum(np.floor((b[:, 1] - 1) * self.sy), 0).astype(int)
        hi = np.minimum(np.ceil((b[:, 3] + 1) * self.sy), self.height).astype(int)
        xl = np.maximum(np.floor((b[:, 0] - 1) * self.sx), 0).astype(int)
        xh = np.minimum(np.ceil((b[:, 2] + 1) * self.sx), self.width).astype(int)
        order = np.argsort(lo, kind="stable")
        lo, hi, xl, xh = lo[order], hi[order], xl[order], xh[order]
        reach = np.maximum.accumulate(hi)  # a band ends where no earlier box reaches further
        starts = np.flatnonzero(np.r_[True, lo[1:] > reach[:-1]])
        ends = np.r_[starts[1:], len(lo)] - 1
        bands = np.column_stack([np.minimum.reduceat(xl, starts), lo[starts],
                                 np.maximum.reduceat(xh, starts), reach[ends]])
        return [tuple(r) for r in bands.tolist()]

    def _refine(self, gray: np.ndarray, lab: tuple[np.ndarray, np.ndarray], dets: np.ndarray,
                bands: list[tuple[int, int, int, int]]) -> np.ndarray:
        """Replace the low-res centroids (and the reported boxes with centre="box") in `dets`
        by those of the full-res foreground (difference to the full-res background above
        threshold) lying within one low-res pixel of the blob's own low-res pixels (`lab`:
        (grown, keep): per low-res pixel, flat, the label of the blob grown by one pixel that
        holds it (0 = none; where two blobs are that close, the higher label takes the pixel),
        and per label the row of `dets` (-1 = none); `bands`: full-res regions holding the
        blobs, _bands()).
        Blobs with too little full-res foreground keep their values. Vectorised over all
        blobs (one pass over the foreground pixels). Returns [N] bool: refined."""
        parts = []
        for x0, y0, x1, y1 in bands:
            d = cv2.absdiff(gray[y0:y1, x0:x1], self.bg8[y0:y1, x0:x1])
            p = cv2.findNonZero(cv2.threshold(d, self.thr, 255, cv2.THRESH_BINARY)[1])
            if p is not None:
                parts.append(p.reshape(-1, 2) + np.array([x0, y0], np.int32))
        m = len(dets)
        if not parts:
            return np.zeros(m, bool)
        pts = np.concatenate(parts) if len(parts) > 1 else parts[0]
        grown, keep = lab
        row = keep[grown[self._row_of[pts[:, 1]] + self._col_of[pts[:, 0]]].astype(np.intp)]
        # moments without selecting the blobs' pixels first: pixels of no blob (row -1) go to
        # an extra bin m (integer sums, exact in float64: the same values)
        row[row < 0] = m
        if self.keep_pixels:
            sel = row < m
            if sel.any():
                self._fg = (row[sel], pts[sel, 0], pts[sel, 1])  # for pixels()
        m00 = np.bincount(row, minlength=m + 1)[:m]
        good = (m00 >= 0.25 * self.conf.min_area) & (m00 > 0)
        if good.any():
            p = pts.T.astype(np.float64)
            mx = np.bincount(row, weights=p[0], minlength=m + 1)[:m]
            my = np.bincount(row, weights=p[1], minlength=m + 1)[:m]
            dets[good, 0] = mx[good] / m00[good] + 0.5
            dets[good, 1] = my[good] / m00[good] + 0.5
            if self.box_centre:
                self._refine_boxes(dets, good, row, pts)
        return good

    @staticmethod
    def _refine_boxes(dets: np.ndarray, good: np.ndarray, row: np.ndarray, pts: np.ndarray) -> None:
        """The reported boxes (columns 5-8) of the refined blobs `good`: the bounding boxes of
        their full-res foreground pixels pts [P x 2] (row: their row of dets, len(dets) = no
        blob). They come band by band in raster order (_refine: findNonZero), so a run of
        consecutive pixels of one blob in one image row is ordered by x: the extents are
        taken over the runs' ends (far fewer than the pixels; no sort of the pixels)."""
        px, py = pts[:, 0], pts[:, 1]
        brk = np.flatnonzero((row[1:] != row[:-1]) | (py[1:] != py[:-1])) + 1
        first, last = np.r_[0, brk], np.r_[brk, len(row)] - 1
        order = np.argsort(row[first], kind="stable")
        first, last = first[order], last[order]
        r = row[first]
        starts = np.flatnonzero(np.r_[True, r[1:] != r[:-1]])
        r = r[starts]
        x0, x1 = np.minimum.reduceat(px[first], starts), np.maximum.reduceat(px[last], starts) + 1
        y0, y1 = np.minimum.reduceat(py[first], starts), np.maximum.reduceat(py[first], starts) + 1
        g = r < len(dets)
        g[g] = good[r[g]]
        r, x0, x1, y0, y1 = r[g], x0[g], x1[g], y0[g], y1[g]
        dets[r, 5], dets[r, 6] = (x0 + x1) / 2, (y0 + y1) / 2
        dets[r, 7], dets[r, 8] = x1 - x0, y1 - y0

    def background(self) -> np.ndarray | None:
        """The full-res background, full-range grey (uint8), or None before any frame."""
        if self.bg8 is None:
            return None
        return self.bg8 if self.lut is None else cv2.LUT(self.bg8, self.lut)


# ---------------------------------------------------------------- association
def reported(dets: np.ndarray) -> np.ndarray:
    """[N x 4] x, y, w, h that tracks report for detections or measurements (Detector.detect
    columns): the reported box (columns 5-8, TrackerConf.centre "box") where it is set, else
    the centroid and box (columns 0-3)."""
    if dets.shape[1] < 9:
        return dets[:, :4]
    box = dets[:, 5:9]
    return np.where(np.isfinite(box[:, :1]), box, dets[:, :4])


class MultiTracker:
    """Constant-velocity Kalman filters (state x, y, vx, vy per track, batched) with
    Hungarian assignment and gating, birth after `min_hits`, death after `max_gap` misses."""

    F = np.array([[1, 0, 1, 0], [0, 1, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1]], float)
    H = np.array([[1, 0, 0, 0], [0, 1, 0, 0]], float)

    def __init__(self, conf: TrackerConf):
        self.c = conf
        k = conf.detect_every  # one step = k frames: velocities per step, gaps in steps
        self.max_gap = max(1, -(-conf.max_gap // k))
        self.v_var = 25.0 * k * k
        q = (conf.process_noise * k * k) ** 2
        G = np.array([[0.5, 0], [0, 0.5], [1, 0], [0, 1]])
        self.Q = G @ G.T * q
        self.R = np.eye(2) * conf.measurement_noise**2
        self.x = np.zeros((0, 4))
        self.P = np.zeros((0, 4, 4))
        self.ids = np.zeros(0, int)
        self.hits = np.zeros(0, int)
        self.misses = np.zeros(0, int)
        self.merged = np.zeros(0, int)
        self.app = np.zeros(0)  # running mean grey of each track's foreground
        self.wh = np.zeros((0, 2))  # running mean box size (w, h)
        self.next_id = 0
        self.out: list[np.ndarray] = []  # per step: [k x 6] track id, frame, x, y, w, h
        self.confirmed: set[int] = set()

    def _update(self, frame: int, ti: np.ndarray, meas: np.ndarray, r_scale: float = 1.0) -> None:
        """Kalman update of tracks ti with measurements meas [k x 4+] (x, y, w, h, optional
        mean grey and reported box: Detector.detect columns)."""
        P = self.P[ti]
        S = P[:, :2, :2] + self.R * r_scale
        det = S[:, 0, 0] * S[:, 1, 1] - S[:, 0, 1] * S[:, 1, 0]
        Si = np.stack([S[:, 1, 1], -S[:, 0, 1], -S[:, 1, 0], S[:, 0, 0]], axis=1).reshape(-1, 2, 2) / det[:, None, None]
        K = P[:, :, :2] @ Si
        y = meas[:, :2] - self.x[ti, :2]
        self.x[ti] = self.x[ti] + np.einsum("nij,nj->ni", K, y)
        self.P[ti] = P - K @ P[:, :2, :]
        self.out.append(np.column_stack([self.ids[ti], np.full(len(ti), frame), reported(meas)]))
        if meas.shape[1] > 4:
            g = meas[:, 4]
            old = self.app[ti]
            self.app[ti] = np.where(np.isfinite(old), 0.8 * old + 0.2 * g, g)
        self.wh[ti] = 0.8 * self.wh[ti] + 0.2 * meas[:, 2:4]
        self.hits[ti] += 1
        self.misses[ti] = 0

    def _split(self, inside: np.ndarray, merged_d: np.ndarray, dets: np.ndarray,
               pixels: tuple[np.ndarray, np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Measurements of the tracks inside merged blobs that are big enough to hold them
        (box area at least split_area_ratio x the largest member's typical box): the blob's
        foreground pixels are assigned to the nearest member (distance in units of the
        members' typical box sizes, seeded at their predictions, three k-means rounds).
        Returns the track indices and their measurements [k x dets columns] (x, y, the
        track's typical w, h; appearance columns the track's own)."""
        taken = np.zeros(len(self.x), bool)
        todo = []  # (det, members) of the blobs big enough for their members
        for j in np.flatnonzero(merged_d):
            mem = np.flatnonzero(inside[:, j] & ~taken)
            if len(mem) < 2:
                continue
            taken[mem] = True
            if self.c.split_min_aspect > 0 and (self.wh[mem, 1] < self.c.split_min_aspect * self.wh[mem, 0]).any():
                continue
            if dets[j, 2] * dets[j, 3] >= self.c.split_area_ratio * (self.wh[mem, 0] * self.wh[mem, 1]).max():
                todo.append((j, mem))
        tis, meas = [], []
        if not todo:
            return np.zeros(0, int), np.zeros((0, dets.shape[1]))
        row, px, py = pixels
        keep = np.isin(row, [j for j, _ in todo])
        row, px, py = row[keep], px[keep], py[keep]
        order = np.argsort(row, kind="stable")
        bounds = np.searchsorted(row[order], np.arange(len(dets) + 1))
        for j, mem in todo:
            sw, sh = self.wh[mem, 0], self.wh[mem, 1]
            sel = order[bounds[j]:bounds[j + 1]]
            if len(sel) < 4 * len(mem):
                continue
            x, y = px[sel] + 0.5, py[sel] + 0.5
            cx, cy = self.x[mem, 0].copy(), self.x[mem, 1].copy()
            if self.c.split_assign == "depth":
                m = self._split_depth(x, y, cx, cy, sw, sh, dets.shape[1])
                if m is not None:
                    if m.shape[1] > 4:
                        m[:, 4] = self.app[mem]
                    tis.append(mem)
                    meas.append(m)
                continue
            for _ in range(3):
                lab = np.argmin(((x[:, None] - cx) / sw) ** 2 + ((y[:, None] - cy) / sh) ** 2, axis=1)
                cnt = np.bincount(lab, minlength=len(mem))
                if (cnt == 0).any():
                    break
                cx = np.bincount(lab, weights=x, minlength=len(mem)) / cnt
                cy = np.bincount(lab, weights=y, minlength=len(mem)) / cnt
            else:
                m = np.full((len(mem), dets.shape[1]), np.nan)
                m[:, :4] = np.column_stack([cx, cy, sw, sh])
                if m.shape[1] > 4:
                    m[:, 4] = self.app[mem]
                tis.append(mem)
                meas.append(m)
        if not tis:
            return np.zeros(0, int), np.zeros((0, dets.shape[1]))
        return np.concatenate(tis), np.concatenate(meas)

    @staticmethod
    def _split_depth(x: np.ndarray, y: np.ndarray, cx: np.ndarray, cy: np.ndarray, sw: np.ndarray, sh: np.ndarray,
                     ncols: int) -> np.ndarray | None:
        """split_assign "depth": pixels (x, y) [P] (pixel centres) of one merged blob shared
        out among its k members (predicted centres cx, cy and typical sizes sw, sh [k]):
        inside several members' predicted boxes a pixel goes to the box reaching lowest in
        the image (the nearest object hides the others); outside all, the boxes grown by one
        pixel (prediction error) decide the same way; outside those, the nearest member in
        box units. Returns [k x ncols] measurements (the centroid of each member's pixels,
        its typical w, h; with ncols 9 (TrackerConf.centre "box") the reported box in columns
        5-8: the middle of the bounding box of its pixels inside its predicted box, its
        typical w, h; other columns NaN) or None when a member gets no pixel."""
        ax, ay = np.abs(x[:, None] - cx), np.abs(y[:, None] - cy)
        exact = (ax <= 0.5 * sw) & (ay <= 0.5 * sh)
        inside = (ax <= 0.5 * sw + 1) & (ay <= 0.5 * sh + 1)
        # the boxes themselves first, their one-pixel margins (prediction error) second
        inside = np.where(exact.any(axis=1)[:, None], exact, inside)
        bottom = np.where(inside, (cy + 0.5 * sh)[None, :], -np.inf)
        near = np.argmin(((x[:, None] - cx) / sw) ** 2 + ((y[:, None] - cy) / sh) ** 2, axis=1)
        lab = np.where(inside.any(axis=1), np.argmax(bottom, axis=1), near)
        k = len(cx)
        cnt = np.bincount(lab, minlength=k)
        if (cnt == 0).any():
            return None
        m = np.full((k, ncols), np.nan)
        m[:, 0] = np.bincount(lab, weights=x, minlength=k) / cnt
        m[:, 1] = np.bincount(lab, weights=y, minlength=k) / cnt
        m[:, 2], m[:, 3] = sw, sh
        if ncols >= 9:
            own = inside[np.arange(len(x)), lab]
            for i in range(k):
                sel = own & (lab == i)
                if sel.any():  # pixel centres: the box spans half a pixel beyond them
                    m[i, 5] = 0.5 * (x[sel].min() + x[sel].max())
                    m[i, 6] = 0.5 * (y[sel].min() + y[sel].max())
                    m[i, 7], m[i, 8] = sw[i], sh[i]
        return m

    def _assign(self, dets: np.ndarray, dx: np.ndarray, dy: np.ndarray, adx: np.ndarray, ady: np.ndarray,
                gate: np.ndarray, confirmed: np.ndarray, skip_t: np.ndarray, skip_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hungarian assignment of predictions to detections (dx, dy: prediction minus
        detection, adx, ady their absolute values) within each track's gate, the tracks
        skip_t and detections skip_d left out. Returns the matched track and detection indices."""
        c = self.c
        # the cost of the pairs within the gate (distance, plus the appearance term),
        # else big; computed only where |dx| and |dy| are within it (hypot is at least
        # either, exactly): a fraction of the pairs
        pair = (adx <= gate[:, None]) & (ady <= gate[:, None]) & ~skip_t[:, None] & ~skip_d
        ti, di = np.nonzero(pair)
        d = np.hypot(dx[ti, di], dy[ti, di])
        ok = d <= gate[ti]
        ti, di, d = ti[ok], di[ok], d[ok]
        # confirmed tracks first: tentative ones pay a penalty larger than any gate
        cost_p = d + np.where(confirmed[ti], 0.0, 2 * c.gate_px)
        if c.appearance_weight > 0 and dets.shape[1] > 4:
            dg = np.abs(self.app[ti] - dets[di, 4])
            dg[np.isnan(dg)] = 0.0
            cost_p += c.appearance_weight * dg
        big = 1e6
        cost = np.full((len(self.x), len(dets)), big)
        cost[ti, di] = cost_p
        ti, di = linear_sum_assignment(cost)
        ok = cost[ti, di] < big
        return ti[ok], di[ok]

    def step(self, frame: int, dets: np.ndarray, pixels: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> None:
        """One frame: dets [N x 4+] x, y (centre), w, h, full-res pixels (then optional
        appearance columns); pixels (Detector.pixels()): each detection's foreground pixels,
        used to split merged blobs (split_area_ratio)."""
        c = self.c
        n = len(self.x)
        if not n and not len(dets):
            return
        # predict: x += v; P = F P F^T + Q in closed form (F = [[I, I], [0, I]], 2 x 2 blocks)
        self.x[:, :2] += self.x[:, 2:]
        P = self.P
        P[:, :2, :] += P[:, 2:, :]
        P[:, :, :2] += P[:, :, 2:]
        P += self.Q
        matched_t = np.zeros(n, bool)
        matched_d = np.zeros(len(dets), bool)
        if n and len(dets):
            # merged blobs: a detection whose box holds the predictions of two or more
            # confirmed tracks (merge_rule) updates none of them (they coast through the
            # merge), unless it is big enough to hold them (split_area_ratio) and they are upright
            # (split_min_aspect): then its pixels are shared out. Measured (session 6):
            # pedestrians (croatia) halve their identity switches, but croatia's
            # reconstruction then misses and its sync margin shrinks; for wide objects (cars,
            # ships, bikes in part tracks) the split kept two tracks on one object alive;
            # off by default: on timesq it cut switches by 6-8 % but its sync then failed
            confirmed = self.hits >= c.min_hits
            dx = np.subtract.outer(self.x[:, 0], dets[:, 0])
            dy = np.subtract.outer(self.x[:, 1], dets[:, 1])
            adx, ady = np.abs(dx), np.abs(dy)
            inside = (adx <= 0.5 * dets[:, 2]) & (ady <= 0.5 * dets[:, 3])
            inside &= confirmed[:, None]
            sig = np.sqrt(np.maximum(self.P[:, 0, 0], self.P[:, 1, 1]) + c.measurement_noise**2)
            gate = np.clip(c.gate_sigma * sig, c.min_gate_px, c.gate_px)
            # a young track does not know its velocity yet: fast objects need a wider gate
            gate = np.where(confirmed, gate, np.maximum(gate, c.birth_gate_px))
            no_t, no_d = np.zeros(n, bool), np.zeros(len(dets), bool)
            pre = None  # the assignment without merges, when the rule needed it
            if c.merge_rule == "unclaimed" and (np.count_nonzero(inside, axis=0) >= 2).any():
                # a prediction inside two boxes, one of which the assignment without merges
                # gives it, belongs to that one only (an object half hidden behind another
                # one, detected on its own)
                pre = ti, di = self._assign(dets, dx, dy, adx, ady, gate, confirmed, no_t, no_d)
                own = np.zeros_like(inside)
                own[ti, di] = inside[ti, di]
                inside &= own | ~own.any(axis=1, keepdims=True)
            merged_d = np.count_nonzero(inside, axis=0) >= 2
            merged_t = np.count_nonzero(inside[:, merged_d], axis=1) > 0 if merged_d.any() else no_t
            split_ti = np.zeros(0, int)
            if c.split_area_ratio > 0 and pixels is not None and merged_d.any():
                split_ti, split_meas = self._split(inside, merged_d, dets, pixels)
            self.merged[merged_t] += 1
            matched_t |= merged_t
            matched_d |= merged_d
            if pre is not None and not merged_d.any():
                ti, di = pre  # nothing left out: the same assignment
            else:
                ti, di = self._assign(dets, dx, dy, adx, ady, gate, confirmed, merged_t, merged_d)
            if len(ti):
                self._update(frame, ti, dets[di])
                self.merged[ti] = 0
                matched_t[ti] = True
                matched_d[di] = True
            if len(split_ti):
                self._update(frame, split_ti, split_meas, c.split_r_scale)
                self.merged[split_ti] = 0
            # a track merged for too long counts as missing
            self.misses[merged_t & (self.merged > 3 * self.max_gap)] += 1
        self.misses[~matched_t] += 1
        # death: tentative tracks die at their first miss, confirmed ones after max_gap
        dead = (~matched_t) & ((self.hits < c.min_hits) | (self.misses > self.max_gap))
        self.confirmed.update(self.ids[self.hits >= c.min_hits].tolist())
        keep = ~dead
        self.x, self.P, self.ids = self.x[keep], self.P[keep], self.ids[keep]
        self.hits, self.misses, self.merged = self.hits[keep], self.misses[keep], self.merged[keep]
        self.app = self.app[keep]
        self.wh = self.wh[keep]
        # birth
        new = dets[~matched_d]
        if len(new):
            m = len(new)
            x = np.zeros((m, 4))
            x[:, :2] = new[:, :2]
            P = np.tile(np.diag([c.measurement_noise**2, c.measurement_noise**2, self.v_var, self.v_var]), (m, 1, 1))
            ids = np.arange(self.next_id, self.next_id + m)
            self.next_id += m
            self.out.append(np.column_stack([ids, np.full(m, frame), reported(new)]))
            self.x = np.vstack([self.x, x])
            self.P = np.concatenate([self.P, P])
            self.ids = np.concatenate([self.ids, ids])
            self.hits = np.concatenate([self.hits, np.ones(m, int)])
            self.misses = np.concatenate([self.misses, np.zeros(m, int)])
            self.merged = np.concatenate([self.merged, np.zeros(m, int)])
            self.app = np.concatenate([self.app, new[:, 4] if new.shape[1] > 4 else np.full(m, np.nan)])
            self.wh = np.concatenate([self.wh, new[:, 2:4]])

    def finish(self) -> pd.DataFrame:
        """All confirmed tracks as a raw table (measured rows only, score 1)."""
        self.confirmed.update(self.ids[self.hits >= self.c.min_hits].tolist())
        if not self.out:
            return empty_tracks()
        a = np.concatenate(self.out)
        a = a[np.isin(a[:, 0], np.fromiter(self.confirmed, float, len(self.confirmed)))]
        return _table(a)


def rows_to_table(rows: dict[int, list[tuple]], score: float = 1.0) -> pd.DataFrame:
    """Table from {track id: [(frame, x, y, w, h)]}."""
    parts = [np.column_stack([np.full(len(rr), tid, float), np.asarray(rr, float)]) for tid, rr in rows.items() if rr]
    return _table(np.concatenate(parts), score) if parts else empty_tracks()


def _table(a: np.ndarray, score: float = 1.0) -> pd.DataFrame:
    """Table from rows [N x 6] track id, frame, x, y, w, h."""
    df = pd.DataFrame(
        {
            "track_id": a[:, 0].astype(np.int64),
            "frame": a[:, 1].astype(np.int64),
            "x": a[:, 2],
            "y": a[:, 3],
            "w": a[:, 4],
            "h": a[:, 5],
            "score": score,
        }
    )
    return df.sort_values(["track_id", "frame"]).reset_index(drop=True)


# ---------------------------------------------------------------- post-processing
def _groups(tracks: pd.DataFrame) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """Tracks sorted by (track_id, frame) and the start/stop row of each track."""
    t = tracks.sort_values(["track_id", "frame"], kind="stable").reset_index(drop=True)
    ids = t.track_id.to_numpy()
    starts = np.flatnonzero(np.r_[True, ids[1:] != ids[:-1]])
    stops = np.r_[starts[1:], len(ids)]
    return t, starts, stops


def bridge_gaps(tracks: pd.DataFrame) -> pd.DataFrame:
    """Fill missing frames inside each track by linear interpolation (score 0)."""
    if tracks.empty:
        return empty_tracks()
    t, starts, stops = _groups(tracks)
    f = t.frame.to_numpy()
    ids = t.track_id.to_numpy()
    cols = {c: t[c].to_numpy(float) for c in ("x", "y", "w", "h", "score")}
    out = {k: [] for k in ("track_id", "frame", "x", "y", "w", "h", "score")}
    for a, b in zip(starts, stops):
        ff = f[a:b]
        frames = np.arange(ff[0], ff[-1] + 1)
        out["track_id"].append(np.full(len(frames), ids[a]))
        out["frame"].append(frames)
        for c in ("x", "y", "w", "h"):
            out[c].append(np.interp(frames, ff, cols[c][a:b]) if len(frames) != len(ff) else cols[c][a:b])
        sc = np.zeros(len(frames))
        sc[ff - ff[0]] = cols["score"][a:b]
        out["score"].append(sc)
    df = pd.DataFrame({k: np.concatenate(v) for k, v in out.items()})
    return df.astype({"track_id": np.int64, "frame": np.int64})


def _ends(tracks: pd.DataFrame, k: int = 8) -> pd.DataFrame:
    """Per track: first/last frame, typical size, and at each end an anchor (frame and
    position of the first/last full-size point: a partly hidden object's centre is biased)
    with the velocity of a line fit over the k full-size points there."""
    t, starts, stops = _groups(tracks)
    f = t.frame.to_numpy(float)
    xy = t[["x", "y"]].to_numpy()
    w, h = t.w.to_numpy(), t.h.to_numpy()
    area = w * h
    ids = t.track_id.to_numpy()
    recs = []
    for a, b in zip(starts, stops):
        full = area[a:b] >= 0.7 * np.median(area[a:b])
        ff_all, pp_all = (f[a:b][full], xy[a:b][full]) if full.sum() >= 2 else (f[a:b], xy[a:b])
        rec = [ids[a], f[a], f[b - 1], float(np.median(np.minimum(w[a:b], h[a:b])))]
        for head in (True, False):
            ff, pp = (ff_all[:k], pp_all[:k]) if head else (ff_all[-k:], pp_all[-k:])
            if len(ff) >= 2 and ff[-1] > ff[0]:
                fc = ff - ff.mean()
                v = (fc[:, None] * (pp - pp.mean(axis=0))).sum(axis=0) / (fc**2).sum()
            else:
                v = np.zeros(2)
            i = 0 if head else -1
            rec += [ff[i], *pp[i], *v]
        recs.append(rec)
    cols = ["track_id", "start", "end", "size", "sf", "sx", "sy", "svx", "svy", "ef", "ex", "ey", "evx", "evy"]
    return pd.DataFrame(recs, columns=cols)


def link_tracklets(tracks: pd.DataFrame, conf: TrackerConf) -> tuple[pd.DataFrame, int]:
    """Join track pieces: track B continues track A when B starts 1..link_gap frames after A
    ends and each end, extrapolated at constant velocity across the gap, lands within
    link_px + link_px_per_frame * gap + half the object size (min of w, h) of the other (Hungarian on the mean of both misses).
    Returns the relabelled tracks and the number of links."""
    if tracks.empty or conf.link_gap <= 0:
        return tracks, 0
    e = _ends(tracks)
    n = len(e)
    gap = e.start.to_numpy()[None, :] - e.end.to_numpy()[:, None]  # [A x B]
    ok = (gap >= 1) & (gap <= conf.link_gap)
    if not ok.any():
        return tracks, 0
    span = e.sf.to_numpy()[None, :] - e.ef.to_numpy()[:, None]  # between the anchors
    fwd = np.hypot(
        e.ex.to_numpy()[:, None] + e.evx.to_numpy()[:, None] * span - e.sx.to_numpy()[None, :],
        e.ey.to_numpy()[:, None] + e.evy.to_numpy()[:, None] * span - e.sy.to_numpy()[None, :],
    )
    bwd = np.hypot(
        e.sx.to_numpy()[None, :] - e.svx.to_numpy()[None, :] * span - e.ex.to_numpy()[:, None],
        e.sy.to_numpy()[None, :] - e.svy.to_numpy()[None, :] * span - e.ey.to_numpy()[:, None],
    )
    cost = 0.5 * (fwd + bwd)
    # a partly hidden object's centre shifts by up to half its size
    size = np.maximum(e["size"].to_numpy()[:, None], e["size"].to_numpy()[None, :])
    lim = conf.link_px + conf.link_px_per_frame * gap + 0.5 * size
    cost = np.where(ok & (fwd <= lim) & (bwd <= lim), cost, 1e6)
    ai, bi = linear_sum_assignment(cost)
    keep = cost[ai, bi] < 1e6
    nxt = dict(zip(ai[keep].tolist(), bi[keep].tolist()))
    root = np.arange(n)
    for a in sorted(nxt, key=lambda a: e.start.iloc[a]):
        root[nxt[a]] = root[a]
    # follow chains to their first piece
    for i in range(n):
        r = i
        while root[r] != r:
            r = root[r]
        root[i] = r
    mapping = dict(zip(e.track_id.tolist(), e.track_id.to_numpy()[root].tolist()))
    out = tracks.assign(track_id=tracks.track_id.map(mapping).astype(np.int64))
    out = out.sort_values(["track_id", "frame"]).drop_duplicates(["track_id", "frame"]).reset_index(drop=True)
    return out, int(keep.sum())


def group_tracks(tracks: pd.DataFrame, fps: float, conf: TrackerConf) -> tuple[pd.DataFrame, int]:
    """Join the tracks of one rigid object's parts (TrackerConf.group_*): tracks A and B are
    parts of one object when, over their common frames (at least group_min_s seconds and
    group_min_overlap of the shorter track), their boxes are within group_px of each other
    (gap between the boxes; in 80 % of the frames) and the offset between their centres
    stays within group_tol_px of its median (90th percentile). Pairs are joined
    transitively (connected components); a group's box per frame is the union of its
    members' boxes there, its centre the middle of that box, its score the members' best.
    Returns the tracks with each group as one track (id of its first member) and the
    number of tracks joined into another."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    if tracks.empty or conf.group_px <= 0:
        return tracks, 0
    t = tracks[["track_id", "frame", "x", "y", "w", "h"]]
    pairs = t.merge(t, on="frame", suffixes=("_a", "_b"))
    pairs = pairs[pairs.track_id_a < pairs.track_id_b]
    if pairs.empty:
        return tracks, 0
    dx = (pairs.x_b - pairs.x_a).to_numpy()
    dy = (pairs.y_b - pairs.y_a).to_numpy()
    gap = np.maximum(np.abs(dx) - 0.5 * (pairs.w_a + pairs.w_b).to_numpy(),
                     np.abs(dy) - 0.5 * (pairs.h_a + pairs.h_b).to_numpy())
    p = pd.DataFrame({"a": pairs.track_id_a.to_numpy(), "b": pairs.track_id_b.to_numpy(), "dx": dx, "dy": dy,
                      "near": gap <= conf.group_px})
    # only pairs that are near at all; then per pair: common frames, nearness, offset drift
    near_any = p.groupby(["a", "b"]).near.transform("any").to_numpy()
    p = p[near_any]
    if p.empty:
        return tracks, 0
    g = p.groupby(["a", "b"])
    med = g[["dx", "dy"]].transform("median")
    p = p.assign(dev=np.hypot(p.dx - med.dx, p.dy - med.dy))
    g = p.groupby(["a", "b"])
    st = pd.DataFrame({"n": g.size(), "near": g.near.mean(), "dev": g.dev.quantile(0.9)})
    length = tracks.groupby("track_id").size()
    shorter = np.minimum(length.reindex(st.index.get_level_values(0)).to_numpy(),
                         length.reindex(st.index.get_level_values(1)).to_numpy())
    every = max(1, conf.detect_every)
    ok = ((st.n.to_numpy() * every >= conf.group_min_s * fps) & (st.n.to_numpy() >= conf.group_min_overlap * shorter)
          & (st.near.to_numpy() >= 0.8) & (st.dev.to_numpy() <= conf.group_tol_px))
    if not ok.any():
        return tracks, 0
    ids = length.index.to_numpy()
    pos = {int(v): k for k, v in enumerate(ids)}
    a = np.array([pos[int(v)] for v in st.index.get_level_values(0)[ok]])
    b = np.array([pos[int(v)] for v in st.index.get_level_values(1)[ok]])
    n_comp, comp = connected_components(coo_matrix((np.ones(len(a)), (a, b)), shape=(len(ids), len(ids))), directed=False)
    root = pd.Series(ids, index=ids).groupby(comp).transform("min")  # smallest id of each group
    gid = tracks.track_id.map(root).astype(np.int64)
    x0, x1 = tracks.x - tracks.w / 2, tracks.x + tracks.w / 2
    y0, y1 = tracks.y - tracks.h / 2, tracks.y + tracks.h / 2
    u = pd.DataFrame({"track_id": gid, "frame": tracks.frame, "x0": x0, "x1": x1, "y0": y0, "y1": y1,
                      "score": tracks.score}).groupby(["track_id", "frame"], sort=True)
    u = u.agg(x0=("x0", "min"), x1=("x1", "max"), y0=("y0", "min"), y1=("y1", "max"), score=("score", "max")).reset_index()
    out = pd.DataFrame({"track_id": u.track_id.astype(np.int64), "frame": u.frame.astype(np.int64),
                        "x": (u.x0 + u.x1) / 2, "y": (u.y0 + u.y1) / 2, "w": u.x1 - u.x0, "h": u.y1 - u.y0,
                        "score": u.score.astype(float)})
    return out, int(len(ids) - n_comp)


def drop_duplicates(tracks: pd.DataFrame, conf: TrackerConf) -> tuple[pd.DataFrame, int]:
    """Drop a track that, over most (dup_fraction) of its frames, runs within dup_px of a
    longer track (one object followed twice, e.g. two fragments of one blob)."""
    from scipy.spatial import cKDTree

    if tracks.empty or conf.dup_px <= 0:
        return tracks, 0
    t = tracks.reset_index(drop=True)
    # same-frame pairs only: frames spread far apart along a third axis
    pts = np.column_stack([t.x.to_numpy(), t.y.to_numpy(), t.frame.to_numpy() * (10 * conf.dup_px + 1e3)])
    pairs = cKDTree(pts).query_pairs(conf.dup_px, output_type="ndarray")
    if not len(pairs):
        return tracks, 0
    ids = t.track_id.to_numpy()
    a, b = ids[pairs[:, 0]], ids[pairs[:, 1]]
    keep = a != b
    a, b = a[keep], b[keep]
    length = t.groupby("track_id").size()
    cnt = pd.Series(1, index=pd.MultiIndex.from_arrays([np.r_[a, b], np.r_[b, a]])).groupby(level=[0, 1]).sum()
    dropped: set[int] = set()
    for tid in length.sort_values(kind="stable").index:  # shortest first
        if tid not in cnt.index.get_level_values(0):
            continue
        partners = cnt.loc[tid]
        partners = partners[(partners >= conf.dup_fraction * length[tid]) & ~partners.index.isin(list(dropped))]
        if len(partners) and (length.reindex(partners.index).to_numpy() >= length[tid]).any():
            dropped.add(int(tid))
    return tracks[~tracks.track_id.isin(dropped)].reset_index(drop=True), len(dropped)


def filter_tracks(tracks: pd.DataFrame, fps: float, conf: TrackerConf) -> tuple[pd.DataFrame, dict]:
    """Drop too-short and stationary tracks, renumber ids 0..n-1 in order of first frame."""
    if tracks.empty:
        return empty_tracks(), {"short": 0, "stationary": 0}
    g = tracks.groupby("track_id")
    dur = (g.frame.max() - g.frame.min() + 1) / max(fps, 1e-6)
    med = g[["x", "y"]].transform("median")
    r = np.hypot(tracks.x - med.x, tracks.y - med.y).groupby(tracks.track_id).max()
    short = dur < conf.min_duration_s
    still = (~short) & (r < conf.min_motion_px)
    keep = dur.index[~short & ~still]
    out = tracks[tracks.track_id.isin(keep)].copy()
    first = out.groupby("track_id").frame.min().sort_values(kind="stable")
    out["track_id"] = out.track_id.map({t: i for i, t in enumerate(first.index)}).astype(np.int64)
    out = out.sort_values(["track_id", "frame"]).reset_index(drop=True)
    return out, {"short": int(short.sum()), "stationary": int(still.sum())}


def post_process(raw: pd.DataFrame, fps: float, conf: TrackerConf) -> tuple[pd.DataFrame, dict]:
    """The steps after the last frame, on the raw tracks (MultiTracker.finish): pieces
    linked across gaps, rigid parts grouped, duplicates dropped, short and stationary
    tracks dropped, gaps bridged. Returns the tracks (schemas.TRACKS) and the counts."""
    linked, n_links = link_tracklets(raw, conf)
    linked, n_grouped = group_tracks(linked, fps, conf)
    linked, n_dups = drop_duplicates(linked, conf)
    tracks, dropped = filter_tracks(linked, fps, conf)
    dropped |= {"links": n_links, "grouped": n_grouped, "duplicates": n_dups}
    return bridge_gaps(tracks), dropped


# ---------------------------------------------------------------- CSRT
def _iou(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """IoU of boxes [N x 4] and [M x 4] given as x, y (centre), w, h."""
    a0, a1 = a[:, None, :2] - a[:, None, 2:] / 2, a[:, None, :2] + a[:, None, 2:] / 2
    b0, b1 = b[None, :, :2] - b[None, :, 2:] / 2, b[None, :, :2] + b[None, :, 2:] / 2
    inter = np.clip(np.minimum(a1, b1) - np.maximum(a0, b0), 0, None).prod(axis=2)
    union = a[:, None, 2:].prod(axis=2) + b[None, :, 2:].prod(axis=2) - inter
    return inter / np.maximum(union, 1e-9)


class CsrtTracks:
    """One cv2 CSRT tracker per object, started from detections, stopped on failure or
    after `csrt_max_unsupported` detection rounds with no overlapping blob."""

    def __init__(self, conf: TrackerConf):
        self.c = conf
        self.active: list[list] = []  # [tracker, id, unsupported, box]
        self.rows: dict[int, list[tuple]] = {}
        self.next_id = 0

    def step(self, frame: int, bgr: np.ndarray, dets: np.ndarray | None) -> None:
        c = self.c
        alive = []
        for tr in self.active:
            ok, box = tr[0].update(bgr)
            if not ok or box[2] <= 0 or box[3] <= 0:
                continue
            x, y, w, h = (float(v) for v in box)
            tr[3] = np.array([x + w / 2, y + h / 2, w, h])
            self.rows[tr[1]].append((frame, *tr[3]))
            alive.append(tr)
        self.active = alive
        if dets is None:
            return
        dets = dets[dets[:, 2] * dets[:, 3] >= c.csrt_min_area] if len(dets) else dets
        boxes = np.array([t[3] for t in self.active]).reshape(-1, 4)
        ov = _iou(boxes, dets) if len(boxes) and len(dets) else np.zeros((len(boxes), len(dets)))
        for i, tr in enumerate(self.active):
            tr[2] = 0 if (ov.shape[1] and ov[i].max() > 0.1) else tr[2] + 1
        self.active = [t for t in self.active if t[2] <= c.csrt_max_unsupported]
        H, W = bgr.shape[:2]
        for j in range(len(dets)):
            if (ov.shape[0] and ov[:, j].max() > 0.1) or len(self.active) >= c.csrt_max_trackers:
                continue
            x, y, w, h = dets[j]
            x0, y0 = int(max(0, x - w / 2)), int(max(0, y - h / 2))
            w1, h1 = int(min(W - x0, np.ceil(w))), int(min(H - y0, np.ceil(h)))
            if w1 < 4 or h1 < 4:
                continue
            params = cv2.TrackerCSRT_Params()
            params.template_size = c.csrt_template_size
            t = cv2.TrackerCSRT_create(params)
            t.init(bgr, (x0, y0, w1, h1))
            tid = self.next_id
            self.next_id += 1
            self.rows[tid] = [(frame, *dets[j])]
            self.active.append([t, tid, 0, dets[j].copy()])

    def finish(self) -> pd.DataFrame:
        return rows_to_table(self.rows)


# ---------------------------------------------------------------- video driver
def _failed(reason: str, **info) -> tuple[pd.DataFrame, dict]:
    log.warning("tracking failed: %s", reason)
    return empty_tracks(), {"status": "failed", "reason": reason, "n_tracks": 0} | info


def _head_frames(frames, n_warm: int, frame_bytes: int, max_bytes: float = 256e6) -> list:
    """The first 3 * n_warm frames of the iterator `frames` (fewer when they would need more
    than max_bytes; fewer when the video is shorter)."""
    n = min(3 * n_warm, max(n_warm, int(max_bytes // max(frame_bytes, 1))))
    return list(itertools.islice(frames, n))


def _warm_grays(head: list, n_warm: int, lut: np.ndarray | None, gray: bool) -> list[np.ndarray]:
    """Full-range grey copies of `n_warm` frames spread over `head` (decoder luma mapped
    through `lut` when given; BGR frames converted)."""
    if not head or n_warm <= 0:
        return []
    have = [k for k, f in enumerate(head) if f is not None]
    if not have:
        return []
    keep = [have[k] for k in np.unique(np.linspace(0, len(have) - 1, min(n_warm, len(have))).round().astype(int))]
    if not gray:
        return [cv2.cvtColor(head[k], cv2.COLOR_BGR2GRAY) for k in keep]
    return [head[k] if lut is None else cv2.LUT(head[k], lut) for k in keep]


class DecodeProbe:
    """Decode-only timing of the same video on a second capture (plain BGR decoding, as
    any OpenCV user reads it), run in chunks interleaved with the tracking so that both
    see the same machine load; at most `budget` frames."""

    def __init__(self, video: Path, budget: int):
        self.cap = cv2.VideoCapture(str(video)) if budget > 0 else None
        self.threads = int(self.cap.get(cv2.CAP_PROP_N_THREADS)) if self.cap is not None else 0
        """FFmpeg decoding threads of the probe's capture (its default: one per core)."""
        self.left = budget
        self.frames, self.seconds, self.cpu, self.thread_cpu = 0, 0.0, 0.0, 0.0

    def run(self, n: int) -> None:
        if self.cap is None or self.left <= 0:
            return
        t, c, m = time.perf_counter(), time.process_time(), time.thread_time()
        k = 0
        for k in range(1, min(n, self.left) + 1):
            if not self.cap.read()[0]:
                self.left = 0
                k -= 1
                break
        self.seconds += time.perf_counter() - t
        self.cpu += time.process_time() - c
        self.thread_cpu += time.thread_time() - m  # of the calling thread only
        self.frames += k
        self.left -= k

    @property
    def fps(self) -> float:
        return self.frames / self.seconds if self.seconds > 0 else float("nan")

    def close(self) -> None:
        if self.cap is not None:
            self.cap.release()


def luma_mapping(video: Path) -> tuple[float, float] | None:
    """(a, b) with BGR-converted grey = a * y + b for the decoder's raw single-channel output y
    (the luma plane of planar YUV with FFmpeg), fitted on the first frame; None when raw
    output is not a usable luma plane (then frames are decoded to BGR)."""
    raw, bgr = cv2.VideoCapture(str(video)), cv2.VideoCapture(str(video))
    try:
        raw.set(cv2.CAP_PROP_CONVERT_RGB, 0)
        ok1, y = raw.read()
        ok2, x = bgr.read()
    finally:
        raw.release()
        bgr.release()
    if not (ok1 and ok2) or y is None or y.ndim != 2 or y.dtype != np.uint8 or y.shape != x.shape[:2]:
        return None
    g = cv2.cvtColor(x, cv2.COLOR_BGR2GRAY)[::2, ::2].ravel().astype(float)
    yy = y[::2, ::2].ravel().astype(float)
    if yy.std() < 2 or g.std() < 2:
        return (1.0, 0.0) if np.abs(g - yy).mean() < 3 else None
    if np.corrcoef(g, yy)[0, 1] < 0.98:
        return None
    a, b = np.polyfit(yy, g, 1)
    return (float(a), float(b)) if 0.8 < a < 1.4 else None


def read_frames(video: Path, gray: bool, decode_threads: int = 0, every: int = 1):
    """Yield decoded frames in order (grey if `gray`, else BGR); decode_threads > 0 sets
    FFmpeg's decoding threads (0 = its default). With every > 1 only every every-th frame is
    retrieved; the others are decoded (grabbed) and yielded as None. Decoding ahead in a
    worker thread: Stage(read_frames(...))."""
    params = [cv2.CAP_PROP_N_THREADS, decode_threads] if decode_threads > 0 else []
    cap = cv2.VideoCapture(str(video), cv2.CAP_FFMPEG, params) if params else cv2.VideoCapture(str(video))
    if params and not cap.isOpened():  # another backend
        cap = cv2.VideoCapture(str(video))
    if gray:
        cap.set(cv2.CAP_PROP_CONVERT_RGB, 0)
    try:
        for j in itertools.count():
            if j % every:
                if not cap.grab():
                    return
                yield None
                continue
            ok, img = cap.read()
            if not ok:
                return
            yield img
    finally:
        cap.release()


class Stage:
    """Iterator over `src` run ahead in a worker thread, at most `depth` items ahead:
    yields fn(item) for each item of `src` in order (the item itself when fn is None; then
    the worker's work is fetching it from src, e.g. decoding). Exceptions raised in the
    worker are raised in the consumer. `lock` is held while the worker works on an item:
    `with stage.lock:` pauses it (the decode-only probe is timed while no stage runs).
    close() stops the worker and waits for it (it also closes nothing else: the consumer
    owns `src`)."""

    _END = object()

    def __init__(self, src, fn=None, depth: int = 4, name: str = "stage"):
        self.src, self.fn = iter(src), fn
        self.q: queue.Queue = queue.Queue(maxsize=depth)
        self.lock = threading.Lock()
        self.stop = threading.Event()
        self.cpu = 0.0  # the worker's CPU seconds, once it has ended
        self.thread = threading.Thread(target=self._work, name=name, daemon=True)
        self.thread.start()

    def _put(self, x) -> None:
        while not self.stop.is_set():
            try:
                self.q.put(x, timeout=0.05)
                return
            except queue.Full:
                pass

    def _work(self) -> None:
        c0 = time.thread_time()
        try:
            self._loop()
        finally:
            self.cpu = time.thread_time() - c0

    def _loop(self) -> None:
        try:
            while not self.stop.is_set():
                if self.fn is None:
                    with self.lock:
                        item = next(self.src, self._END)
                    out = item
                else:
                    item = next(self.src, self._END)
                    if item is self._END:
                        out = item
                    else:
                        with self.lock:
                            out = self.fn(item)
                if item is self._END:
                    break
                self._put((True, out))
        except BaseException as exc:  # handed to the consumer
            self._put((False, exc))
        self._put((True, self._END))

    def __iter__(self):
        return self

    def __next__(self):
        while True:
            try:
                ok, out = self.q.get(timeout=0.05)
                break
            except queue.Empty:
                if self.stop.is_set() or not self.thread.is_alive() and self.q.empty():
                    raise StopIteration from None
        if not ok:
            self.close()
            raise out
        if out is self._END:
            self.close()
            raise StopIteration
        return out

    def close(self) -> None:
        self.stop.set()
        while self.thread.is_alive():
            try:
                self.q.get(timeout=0.05)
            except queue.Empty:
                pass


class _Paused:
    """Context manager: holds the locks of `stages` (downstream first), i.e. no worker is
    working while inside."""

    def __init__(self, stages: list[Stage]):
        self.stages = stages

    def __enter__(self):
        for st in reversed(self.stages):
            st.lock.acquire()

    def __exit__(self, *exc):
        for st in self.stages:
            st.lock.release()


def track_video(
    video: str | Path,
    conf: TrackerConf | dict | str | None = None,
    progress: bool = True,
    fps: float | None = None,
    max_threads: int | None = None,
    background: np.ndarray | None = None,
) -> tuple[pd.DataFrame, dict]:
    """Track moving objects in one video (fps: overrides the container's frame rate, used
    for the duration filter; max_threads: caps conf.threads, e.g. at the rule's cores;
    background: the whole video's background, BGR or full-range grey [H x W], used when
    conf.background is "video" (else sampled here, webcam3d.frames.sample_video)).

    Returns (tracks, info): tracks in schemas.TRACKS (empty on failure), info with status
    ("ok"/"failed"), reason, frames_processed, seconds, fps (frames/s achieved, decode
    included), decode_fps (decode-only frame rate measured in the same run, interleaved),
    fps_ratio, cpu_ratio (the same with process CPU time), n_tracks, video fps/width/height,
    filter counts, and background (the tracker's full-res grey background, uint8, for
    drawing; not JSON: main() drops it). Never raises on bad input: an unopenable video, too
    few frames or no motion give an empty table with status "failed" and the reason.
    """
    from tqdm import tqdm

    conf = make_conf(conf)
    video = Path(video)
    base = {"video": str(video), "method": conf.method, "frames_processed": 0}
    try:
        vi = io.video_info(video)
    except io.InputError as exc:
        return _failed(str(exc), **base)
    fps = fps or (vi["fps"] if vi["fps"] and vi["fps"] > 0 else 25.0)
    base |= {"video_fps": fps, "width": vi["width"], "height": vi["height"]}
    if 0 < vi["frames"] < conf.min_frames:
        return _failed(f"{video}: only {vi['frames']} frames; tracking needs at least {conf.min_frames}", **base)
    bg = None
    if conf.background == "video" and conf.method != "csrt":
        try:
            bg = _video_background(video, vi, background, progress)
        except io.InputError as exc:
            return _failed(str(exc), **base)
    base["initial_background"] = "start" if bg is None else "video"
    cv_threads = cv2.getNumThreads()
    if conf.cv_threads > 0:
        cv2.setNumThreads(conf.cv_threads)
    try:
        return _track_video(video, conf, vi, base, fps, progress, max_threads, bg)
    finally:
        cv2.setNumThreads(cv_threads)


def _video_background(video: Path, vi: dict, background: np.ndarray | None, progress: bool) -> np.ndarray:
    """Full-range grey background [H x W] for TrackerConf.background "video": the given one
    (BGR or grey; InputError when its size is not the video's), else the temporal median of
    frames sampled over the whole video (as the frames stage does)."""
    if background is None:
        from webcam3d.frames import FramesConf, sample_video

        background = sample_video(str(video), FramesConf(), progress=progress)[1]
        log.info("%s: background sampled over the whole video", video)
    if background.shape[:2] != (vi["height"], vi["width"]):
        raise io.InputError(f"{video}: background is {background.shape[1]}x{background.shape[0]}, "
                            f"the video {vi['width']}x{vi['height']}")
    return background if background.ndim == 2 else cv2.cvtColor(background, cv2.COLOR_BGR2GRAY)


def _track_video(video: Path, conf: TrackerConf, vi: dict, base: dict, fps: float, progress: bool,
                 max_threads: int | None = None, background: np.ndarray | None = None) -> tuple[pd.DataFrame, dict]:
    """track_video after the input checks (same returns)."""
    from tqdm import tqdm

    t0, c0 = time.perf_counter(), time.process_time()  # tracking: all but the decode-only probe
    m0 = time.thread_time()
    det = Detector(conf, vi["width"], vi["height"])
    mapping = luma_mapping(video) if conf.decode_gray and conf.method != "csrt" else None
    use_gray = mapping is not None
    if use_gray:
        det.set_input_mapping(*mapping)
    base["decoded_as"] = "luma" if use_gray else "bgr"
    every = conf.detect_every if conf.method != "csrt" else 1
    # threads (TrackerConf.threads): decoding and the low-res segmentation run ahead in
    # worker threads (Stage), paused while the decode-only probe is timed
    n_threads = conf.threads if max_threads is None else max(1, min(conf.threads, max_threads))
    decode_ahead = conf.reader_thread or n_threads >= 3 or (conf.method == "csrt" and n_threads >= 2)
    seg_ahead = n_threads >= 2 and conf.method != "csrt"
    frames = read_frames(video, use_gray, conf.decode_threads, every)
    stages: list[Stage] = []
    src = frames
    if decode_ahead:
        src = Stage(frames, depth=8, name="decode")
        stages.append(src)
    base |= {"threads": n_threads, "decode_ahead": decode_ahead, "segment_ahead": seg_ahead}
    probe, bar = None, None
    try:
        # warm-up frames come from the one decoding pass: the first ones are kept and tracked after
        head = _head_frames(src, conf.warmup_frames, vi["width"] * vi["height"] * (1 if use_gray else 3))
        det.warmup(_warm_grays(head, conf.warmup_frames, det.lut if use_gray else None, use_gray), background)
        base |= {"open_px_used": det.open_px, "speck_fraction": det.speck_fraction, "detect_every": every}
        mt = MultiTracker(conf) if conf.method != "csrt" else None
        cs = CsrtTracks(conf) if conf.method == "csrt" else None
        n_det, n_proc = 0, 0
        bar = tqdm(total=vi["frames"] or None, disable=not progress, unit="frame", desc=f"track {video.name}")
        j = 0
        probe = DecodeProbe(video, conf.decode_probe_frames)
        base["probe_decode_threads"] = probe.threads
        chunk = 25
        n_seg = itertools.count()
        size = (vi["height"], vi["width"])

        def ahead(img):
            """Worker: (frame, grey, its segmentation or None) in the main loop's order."""
            if img is None or img.shape[:2] != size:
                return img, None, None
            gray = img if use_gray else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            segment = next(n_seg) % conf.segment_every == 0 or not conf.refine
            return img, gray, det.segment(gray) if segment else None

        items = itertools.chain(head, src)
        if seg_ahead:
            items = Stage(items, ahead, depth=4, name="segment")
            stages.append(items)
        else:
            items = ((img, None, None) for img in items)
        paused = _Paused(stages)
        for img, gray, seg in items:
            if j % chunk == 0:
                with paused:
                    probe.run(chunk)
            if img is None:  # decoded, not processed (detect_every)
                j += 1
                bar.update()
                continue
            if img.shape[:2] != size:
                return _failed(f"{video}: frame {j} has size {img.shape[1]}x{img.shape[0]}", **base)
            if gray is None:
                gray = img if use_gray else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            if mt is not None:
                dets = det.detect(gray, segment=n_proc % conf.segment_every == 0, seg=seg)
                mt.step(j, dets, det.pixels() if conf.split_area_ratio > 0 else None)
                n_proc += 1
            else:
                dets = reported(det.detect(gray)) if j % conf.csrt_detect_every == 0 else None
                cs.step(j, img, dets)
            n_det += 0 if dets is None else len(dets)
            if j < len(head):
                head[j] = None  # free the buffered frame
            j += 1
            bar.update()
    finally:
        for st in reversed(stages):
            st.close()
        frames.close()
        if probe is not None:
            probe.close()
            bar.close()
    base["frames_processed"] = j
    thread_cpu = [st.cpu for st in stages]
    if j < conf.min_frames:
        return _failed(f"{video}: only {j} frames decoded; tracking needs at least {conf.min_frames}", **base)
    raw = mt.finish() if mt is not None else cs.finish()
    tracks, dropped = post_process(raw, fps, conf)
    # throughput: warm-up, the pass over all frames and post-processing (not the probe)
    seconds = time.perf_counter() - t0 - probe.seconds
    cpu = time.process_time() - c0 - probe.cpu
    achieved = j / seconds if seconds > 0 else float("nan")
    decode_fps = probe.fps
    # CPU time (all threads of this process) per frame: less sensitive to machine load
    cpu_ratio = (probe.cpu / probe.frames) / (cpu / j) if probe.frames and cpu > 0 and probe.cpu > 0 else float("nan")
    # the busiest thread's CPU time bounds the wall time on free cores (threads > 1)
    thread_cpu = [time.thread_time() - m0 - probe.thread_cpu, *thread_cpu]
    busiest = max(thread_cpu)
    busiest_ratio = (probe.cpu / probe.frames) / (busiest / j) if probe.frames and busiest > 0 and probe.cpu > 0 else float("nan")
    base |= {"seconds": seconds, "probe_seconds": probe.seconds, "probe_frames": probe.frames, "fps": achieved,
             "decode_fps": decode_fps, "fps_ratio": achieved / decode_fps, "cpu_seconds": cpu,
             "cpu_ratio": cpu_ratio, "thread_cpu_seconds": thread_cpu, "busiest_thread_ratio": busiest_ratio}
    log.info(
        "%s: %d frames in %.1f s (%.0f frames/s; decode only %.0f frames/s, ratio %.2f), %d detections",
        video, j, seconds, achieved, decode_fps, achieved / decode_fps, n_det,
    )
    base |= {"n_detections": n_det, "n_segmented": det.n_seg, "n_raw_tracks": int(raw.track_id.nunique()), "dropped": dropped}
    base["background"] = det.background()
    if tracks.empty:
        why = "no detections (no motion)" if n_det == 0 else f"{n_det} detections but no track survived filtering"
        return _failed(f"{video}: no moving objects found: {why}", **base)
    n = int(tracks.track_id.nunique())
    log.info("%s: %d tracks (%d raw; dropped %s)", video, n, base["n_raw_tracks"], dropped)
    return TRACKS.validate(tracks), base | {"status": "ok", "reason": "", "n_tracks": n}


# ---------------------------------------------------------------- drawing and entry point
def draw_tracks(background: np.ndarray | None, tracks: pd.DataFrame, size: tuple[int, int] | None = None) -> np.ndarray:
    """BGR image of the tracks (one colour per track, start marked) on the background
    (grey or BGR; None gives a grey canvas of `size` = (width, height))."""
    if background is None:
        w, h = size or (int(tracks.x.max() + 10) if len(tracks) else 640, int(tracks.y.max() + 10) if len(tracks) else 480)
        img = np.full((h, w, 3), 64, np.uint8)
    else:
        img = cv2.cvtColor(background, cv2.COLOR_GRAY2BGR) if background.ndim == 2 else background.copy()
    rng = np.random.default_rng(0)
    for tid, g in tracks.groupby("track_id"):
        col = tuple(int(v) for v in rng.integers(60, 256, 3))
        pts = np.round((g[["x", "y"]].to_numpy() - 0.5) * 4).astype(np.int32)
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, col, 1, cv2.LINE_AA, shift=2)
        cv2.circle(img, tuple(int(v) for v in pts[0] // 4), 3, col, -1)
        cv2.putText(img, str(tid), tuple(int(v) for v in pts[0] // 4 + 4), cv2.FONT_HERSHEY_SIMPLEX, 0.4, col, 1)
    return img


def main(
    conf: TrackerConf | dict | str | None,
    source: dict,
    output_tracks: str | Path,
    output_info: str | Path,
    output_png: str | Path,
    progress: bool = True,
    threads: int | None = None,
    background: str | Path | None = None,
) -> Path:
    """Rule entry: source is the camera's config entry ({video: path} or {tracks: path,
    width, height, fps}); writes tracks.parquet, tracks.json (info) and tracks.png.
    threads: the cores granted to the rule; replaces TrackerConf.threads (at most 3).
    background: the frames stage's background.png (used with TrackerConf.background "video")."""
    if threads is not None and source.get("video"):
        conf = replace(make_conf(conf), threads=max(1, min(3, int(threads))))
    if source.get("tracks"):
        t0 = time.perf_counter()
        try:
            tracks = io.read_supplied_tracks(source["tracks"])
            info = {"status": "ok", "reason": "", "method": "supplied", "n_tracks": int(tracks.track_id.nunique())}
        except io.InputError as exc:
            tracks, info = _failed(str(exc), method="supplied")
        info |= {"source": str(source["tracks"]), "seconds": time.perf_counter() - t0, "frames_processed": 0}
        size = (int(source["width"]), int(source["height"])) if source.get("width") and source.get("height") else None
        background = None
    else:
        bg = io.read_image(background) if background else None
        tracks, info = track_video(source["video"], conf, progress=progress, fps=source.get("fps"), background=bg)
        background = info.pop("background", None)
        size = (info.get("width", 640), info.get("height", 480))
    if info.get("status") == "ok" and not tracks.empty:
        durations = tracks.groupby("track_id").frame.agg(lambda f: f.max() - f.min() + 1)
        fps = source.get("fps") or info.get("video_fps") or 25.0
        info["n_tracks_over_2s"] = int((durations / fps >= 2.0).sum())
    info["conf"] = asdict(make_conf(conf)) if info.get("method") != "supplied" else {}
    io.write_table(tracks, output_tracks, TRACKS)
    io.write_json(info, output_info)
    io.write_image(draw_tracks(background, tracks, size), output_png)
    return Path(output_tracks)


__all__ = ["CONFS", "GaussBackground", "TrackerConf", "make_conf", "track_video", "group_tracks", "draw_tracks", "main"]
