"""Tracker options (TrackerConf), the named presets (CONFS) and make_conf."""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any


@dataclass(frozen=True, kw_only=True)
class TrackerConf:
    """Tracker options. Pixel quantities are full-resolution pixels; times in seconds."""

    # background model
    method: str = "mog2"
    """Detector/tracker: "mog2", "knn" or "gauss" (background subtraction by OpenCV MOG2, OpenCV
    KNN or GaussBackground, one running Gaussian per pixel; then Kalman/Hungarian association)
    or "csrt" (one OpenCV CSRT tracker per object)."""
    scale: float = 0.25
    """Background subtraction runs on frames resized by this factor."""
    downscale: str = "linear"
    """Interpolation of the downscaling: "area", "linear" or "nearest"."""
    history: int = 500
    """Frames of history of the background model: it learns at the constant rate 1 / history."""
    var_threshold: float = 16.0
    """MOG2 and gauss: squared Mahalanobis distance above which a pixel is foreground."""
    dist2_threshold: float = 400.0
    """KNN: squared distance threshold."""
    gauss_fg_rate: float = 0.1
    """gauss: learning rate of the mean at foreground pixels, as a fraction of the background rate."""
    n_mixtures: int = 3
    """MOG2: Gaussians per pixel."""
    detect_shadows: bool = False
    """MOG2/KNN: mark shadows and remove them from the foreground."""
    warmup_frames: int = 60
    """Frames (every third of the first 3 x this many) that train the background model first."""
    background: str = "start"
    """Initial background: "start" (temporal median of the warm-up frames) or "video" (temporal
    median of frames sampled over the whole video, the frames stage's background.png; needs
    each pixel free of objects for over half of the video)."""
    # morphology and blobs (low resolution)
    open_px: int = -1
    """Morphological opening radius on the low-res mask (removes specks); 0 = off; -1 = auto:
    radius 1 when more than `speck_fraction` of the warm-up blobs have at most 2 low-res pixels."""
    speck_fraction: float = 0.5
    """Auto opening: fraction of tiny blobs above which the mask is opened."""
    close_px: int = 0
    """Morphological closing radius on the low-res mask (joins fragments); 0 = off."""
    close_vertical_px: int = 1
    """Vertical-only closing radius on the low-res mask: joins the stacked parts of upright
    objects without joining side-by-side neighbours; 0 = off."""
    close_horizontal_px: int = 0
    """Horizontal-only closing radius on the low-res mask: joins the parts of long, low objects;
    0 = off."""
    min_area: float = 12.0
    """Smallest blob area, full-res pixels."""
    max_area_fraction: float = 0.25
    """Largest blob area as a fraction of the image (bigger blobs are ignored)."""
    # full-resolution refinement
    refine: bool = True
    """Refine each blob's centre and box at full resolution (difference to the background)."""
    centre: str = "moments"
    """Reported object centre: "moments" (centroid of the refined foreground) or "box" (middle
    of its full-res bounding box, with that box's w, h). Association and the Kalman filter
    follow the centroid in both cases."""
    refine_sigma: float = 4.0
    """Full-res refinement threshold in robust noise sigmas of the background difference."""
    refine_min_diff: float = 10.0
    """Lower bound of the refinement threshold, grey levels."""
    bg_update_every: int = 25
    """Update the full-res background every this many frames (masked running average)."""
    bg_alpha: float = 0.12
    """Running-average rate of the full-res background update."""
    # association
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
    """Association cost per grey level of difference between a detection's mean grey and the
    track's running mean, added to the distance (px); 0 = position only."""
    split_area_ratio: float = 0.0
    """A merged blob whose box area is at least this many times its largest member's typical
    box is split: its full-res foreground pixels are shared out among the member tracks, each
    measured at its part's centroid. Smaller merged blobs (or 0 = off) update none of them."""
    split_min_aspect: float = 2.0
    """Split only blobs whose members are all upright (typical box height at least this many
    times the width); 0 = any shape."""
    split_assign: str = "kmeans"
    """How a split blob's pixels are shared out: "kmeans" (nearest member in units of its
    typical box size, seeded at the predictions, three rounds) or "depth" (a pixel inside
    several members' predicted boxes goes to the box reaching lowest in the image, the nearest
    object on a ground plane; a pixel inside none to the nearest member in box units)."""
    merge_rule: str = "unclaimed"
    """When a detection is a merged blob: "inside" (its box holds the predictions of two or
    more confirmed tracks) or "unclaimed" (the same, but a prediction inside two boxes belongs
    only to the one the assignment without merges gives it)."""
    split_r_scale: float = 9.0
    """Split: measurement noise of the parts, times measurement_noise."""
    min_hits: int = 3
    """Detections a new track needs before it is confirmed."""
    # frames processed
    detect_every: int = 1
    """Detect and associate on every this many-th frame only (the others are decoded, not
    processed; their positions are interpolated, score 0). 1 = every frame."""
    segment_every: int = 1
    """Segment (background subtraction, morphology, connected components) only every this
    many-th processed frame; the processed frames between re-measure the last segmentation's
    blobs at full resolution. For objects that move less than one low-res pixel per frame.
    Needs `refine`. 1 = every frame."""
    # coasting and post-processing
    max_gap: int = 10
    """Missed frames a confirmed track survives (coasting); such gaps are bridged."""
    link_gap: int = 30
    """Track pieces separated by up to this many frames may be joined (0 = off)."""
    link_px: float = 6.0
    """Joining tolerance at a one-frame gap, pixels (constant-velocity extrapolation)."""
    link_px_per_frame: float = 0.5
    """Joining tolerance growth per frame of gap, pixels."""
    group_px: float = 0.0
    """Join the tracks of one rigid object's parts: two tracks whose boxes lie within this many
    pixels of each other at a constant offset become one track, the union of their boxes
    (0 = off). Objects travelling side by side at one speed are joined too."""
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
    # CSRT tracker
    csrt_detect_every: int = 5
    """CSRT: run the detector every this many frames to start and check trackers."""
    csrt_min_area: float = 200.0
    """CSRT: smallest blob area that starts a tracker, full-res pixels."""
    csrt_max_unsupported: int = 3
    """CSRT: detection rounds without a supporting blob after which a tracker stops."""
    csrt_max_trackers: int = 20
    """CSRT: most simultaneous trackers."""
    csrt_template_size: int = 100
    """CSRT: template size (smaller is faster)."""
    # decoding, threads, throughput
    decode_gray: bool = True
    """Take the decoder's luma plane directly (FFmpeg, planar YUV; checked against the BGR
    frame, else BGR + conversion) instead of decoding to BGR."""
    reader_thread: bool = False
    """Decode in a second thread while the first one tracks."""
    threads: int = 1
    """Threads of the per-frame pipeline (tracks are identical for any value): 1 = all in one
    thread; 2 = a worker thread decodes each frame and runs its low-res segmentation while
    the main thread measures, refines and associates; 3 = decoding and segmentation in two
    workers. csrt: > 1 only decodes in a second thread."""
    decode_threads: int = 1
    """FFmpeg decoding threads of the tracker's capture (0 = FFmpeg's default, one per core)."""
    min_frames: int = 10
    """Videos with fewer frames are refused (status failed)."""
    cv_threads: int = 1
    """OpenCV worker threads while tracking (0 = OpenCV's default)."""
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
