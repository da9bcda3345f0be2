"""Synchronise cameras from object trajectories (time offset and frame-rate ratio per pair).

Method (after Albl et al. 2017 / Li et al. 2020, extended to many objects, automatic
cross-camera track association and sub-frame accuracy):

1. Each 2D track is split at gaps and fitted with a smoothing spline x(tau), y(tau) on the
   camera's own nominal clock tau = frame / fps (seconds).
2. Clock model of a pair: tau_b = rate * tau_a + offset (rate ~ 1 from the nominal fps).
   Tracks of a are sampled at fixed times; every (sample, track of b) that exists at the mapped
   time is a tentative correspondence. For each offset of a coarse grid covering the whole
   search range, the epipolar consistency of these correspondences is scored: with the static
   fundamental matrix when a reliable one is given (vectorised over all offsets), otherwise with
   an F estimated by MAGSAC++ from the pooled trajectory correspondences themselves. When the
   static scene is planar or distant (one homography H explains the static matches, so F is
   ill-conditioned), the plane + parallax model F = [e_b]_x H leaves only the 2-dof epipole free
   (score_offsets_parallax): chance correspondences between different objects, which a free 7-dof
   F fits at every offset, do not fit it. The score
   is the number of distinct image cells (in both views) covered by inliers, which is immune to
   a hovering or stopped object piling up inliers. The result is a score curve over the offset.
3. The best peaks of the curve are searched again on a fine grid; the best must beat the second
   by `min_peak_ratio` (an obvious peak), else the pair fails as ambiguous. An ambiguous pair
   still refines its best peak and keeps it as `candidate` (status "unreliable") beside its
   unchanged failed record: with more than two cameras, solve_cameras uses a candidate edge only
   when it closes a triangle of pairs within cycle_tol_frames (check_candidates).
4. rate, offset (and F when it is not given) are refined jointly by robust least squares on the
   spline-interpolated correspondences (continuous, sub-frame), alternating with re-association
   of each sample of a to its best track of b, then once more on the associated track pairs only.
   Uncertainty from the Gauss-Newton covariance. A rate within rate_hold_z sigmas of the nominal
   fps ratio is held at nominal (its noise would tilt the mapping away from the overlap).
5. Track pairs whose correspondences are mostly epipolar inliers are reported as associated, when
   their median residual is within the bound of the model's residual kind (reported_pairs).
Without a good static F or plane + parallax peak, the trajectory models are searched H first
(model_order); a good H peak ends the search (stop_at_good_model).

Conventions: pair mapping frame_b = a * frame_a + b (a = rate * fps_b / fps_a, b = offset * fps_b);
in DESIGN.md form with camera a as reference: alpha_a = 1 / fps_a, beta_a = 0,
alpha_b = 1 / (a fps_a), beta_b = -b / (a fps_a) (frame j of camera i at t = alpha_i j + beta_i).
All pixel coordinates are distorted pixels of the track tables unless an `undistort` callable
is given per camera, in which case the given F applies to the undistorted pixels.
"""

from __future__ import annotations

import logging
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Callable

import cv2  # noqa: F401  (import before pycolmap, see HELPERS)
import numpy as np
import pandas as pd
from scipy.interpolate import make_smoothing_spline
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from webcam3d.camera import apply_homography, skew, transfer_error

log = logging.getLogger(__name__)
Array = np.ndarray


@dataclass(frozen=True)
class SyncConf:
    """Synchronisation settings (config section `sync:`)."""

    search_range_s: float = 180.0  # offsets searched: |offset| <= this (s)
    coarse_step_s: float = 0.2  # grid step of the coarse offset search (s)
    fine_step_s: float = 0.02  # grid step around each peak (s)
    fine_coarsen: int = 1  # fine search: first every fine_coarsen-th step, then fine_step_s around its best (1: every step)
    sample_hz: float = 10.0  # samples per second of camera a's tracks
    coarse_max_samples: int = 500  # samples of a used on the coarse grid (even subset)
    fine_max_samples: int = 2500  # samples of a used by the fine search (even subset)
    smooth_s: float = 0.1  # time scale of the smoothing splines (s)
    max_gap_s: float = 1.0  # split tracks at gaps longer than this (s)
    min_track_s: float = 1.0  # drop track segments shorter than this (s)
    inlier_px: float = 3.0  # epipolar inlier threshold (Sampson, px) for fine search and refinement
    coarse_inlier_px: float = 8.0  # threshold on the coarse grid (misalignment up to step/2)
    cell_px: float = 10.0  # size of the cells counted by the support score (px)
    score: str = "pairs"  # support score: "pairs" (cells of consistent track pairs) or "cells" (all inlier cells)
    score_pair_ratio: float = 0.5  # "pairs": a segment pair counts when this share of its overlapping samples are inliers
    score_pair_min: int = 5  # "pairs": ... and at least this many inlier samples
    max_points: int = 600  # correspondences per MAGSAC++ run (random subset beyond), fine search
    ransac_iters: int = 400
    coarse_max_points: int = 250  # the same on the coarse grid
    coarse_ransac_iters: int = 150
    n_peaks: int = 5
    peak_nms_s: float = 1.0  # peaks closer than this are one peak
    min_peak_ratio: float = 1.3  # best peak / second peak (fine scores), else ambiguous
    min_peak_ratio_trajectory: float = 2.0  # the same for models fitted to the trajectories (F, H; P's epipole)
    models: tuple[str, ...] = ("F", "H")  # trajectory-only models tried when no static F (H: planar motion)
    stop_at_good_model: bool = True  # trajectory models searched H first; a good (distinct) peak ends the search
    pair_hyp_multiplicity: float = 2.0  # candidates per sample of a above which track-pair H hypotheses are added
    pair_hyp_max: int = 40  # track-pair hypotheses per offset (half on the coarse grid; 20 missed branhot with one seed in three)
    parallax: bool = True  # plane + parallax model F = [e_b]_x H when a static homography H is given
    parallax_hyp: int = 12  # epipole hypotheses (best candidate track pairs) scored per offset, coarse grid
    parallax_hyp_fine: int = 4  # the same on the fine grids around the peaks
    parallax_coarse_samples: int = 500  # samples of a used by the coarse search of the plane + parallax model (candidate pairs need 2 score_pair_min samples: 250 leaves none on the twins)
    parallax_fine_samples: int = 1000  # samples of a used by the fine search of the plane + parallax model
    parallax_fine_peaks: int = 3  # plane + parallax: coarse peaks searched again on the fine grid (best and rivals)
    peak_hill_share: float = 0.8  # plane + parallax: the best peak's hill is where the coarse score >= this share
    max_hill_s: float = 8.0  # plane + parallax: a hill wider than this (s) is a flat score curve: ambiguous
    static_H_px: float = 2.0  # inlier threshold of the static homography fitted to the verified matches (px)
    static_H_min_inliers: int = 30  # static matches a homography must explain to be used
    check_static: bool = True  # vet a good static F: trajectory models fitted at its peak must not explain far more
    static_min_share: float = 0.25  # static F support must reach this share of the trajectory model's
    min_support: int = 20  # distinct cells with inliers at the best offset, else failed
    refine_iters: int = 4
    refine_rounds: int = 4  # refinements on the associated track pairs, until they no longer change
    refine_max_samples: int = 4000  # correspondences used per refinement step (even subset)
    refine_rate: bool = True  # refine the rate (alpha ratio) jointly with the offset
    max_rate_change: float = 0.01  # a refined rate further than this from nominal (relative) fails the pair
    rate_hold_z: float = 3.0  # a refined rate within this many sigmas of nominal is held at nominal (0: never)
    min_pair_inliers: int = 20  # inlier samples (sample_hz) for a track pair to be reported as associated
    min_pair_ratio: float = 0.8  # inlier fraction of a track pair's overlapping samples
    pair_median_sigmas: float = 3.0  # a pair's median residual must be below this many fit sigmas
    candidates: bool = True  # an ambiguous pair is still refined at its best peak: a candidate for the cycle check of >2 cameras
    seed: int = 0

    @classmethod
    def from_dict(cls, d: dict | None) -> "SyncConf":
        d = dict(d or {})
        known = {k: v for k, v in d.items() if k in cls.__dataclass_fields__}
        if "models" in known:
            known["models"] = tuple(known["models"])
        return cls(**known)


@dataclass
class Segment:
    """One gap-free piece of a 2D track: spline tau (s, own clock) -> (x, y) px on [t0, t1]."""

    track_id: int
    t0: float
    t1: float
    spline: Callable[[Array], Array]
    n: int


@dataclass
class Samples:
    """Points of camera a's segments at fixed times: t [M] (s), xy [M x 2], seg [M], track [M]."""

    t: Array
    xy: Array
    seg: Array
    track: Array


# ---------------------------------------------------------------- splines
def fit_segments(
    tracks: pd.DataFrame,
    fps: float,
    conf: SyncConf = SyncConf(),
    undistort: Callable[[Array], Array] | None = None,
) -> list[Segment]:
    """Split each track (schemas.TRACKS rows) at gaps > max_gap_s and fit a smoothing spline.

    tracks: columns track_id, frame, x, y (px); fps: nominal frame rate. Returns the segments
    longer than min_track_s, ordered by (track_id, t0). undistort maps [N x 2] px -> [N x 2] px.
    """
    if fps <= 0 or not np.isfinite(fps):
        raise ValueError(f"fit_segments: fps must be positive, got {fps}")
    segs: list[Segment] = []
    if len(tracks) == 0:
        return segs
    df = tracks[["track_id", "frame", "x", "y"]].dropna()
    df = df.sort_values(["track_id", "frame"]).drop_duplicates(["track_id", "frame"])
    for tid, g in df.groupby("track_id", sort=True):
        t = g.frame.to_numpy(float) / fps
        xy = g[["x", "y"]].to_numpy(float)
        if undistort is not None:
            xy = np.asarray(undistort(xy), float)
        ok = np.isfinite(xy).all(1)
        t, xy = t[ok], xy[ok]
        if len(t) < 4:
            continue
        cuts = np.flatnonzero(np.diff(t) > conf.max_gap_s) + 1
        for ts, ps in zip(np.split(t, cuts), np.split(xy, cuts)):
            if len(ts) < 6 or ts[-1] - ts[0] < conf.min_track_s:
                continue
            rho = (len(ts) - 1) / (ts[-1] - ts[0])  # samples per second
            lam = rho * conf.smooth_s**4
            spl = make_smoothing_spline(ts, ps, lam=lam)
            segs.append(Segment(int(tid), float(ts[0]), float(ts[-1]), spl, len(ts)))
    return segs


def subsample(sa: Samples, n: int) -> Samples:
    """An evenly spaced subset of at most n samples (all when there are fewer)."""
    if len(sa.t) <= n:
        return sa
    idx = np.unique(np.linspace(0, len(sa.t) - 1, n).round().astype(int))
    return Samples(sa.t[idx], sa.xy[idx], sa.seg[idx], sa.track[idx])


def sample_segments(segs: list[Segment], hz: float) -> Samples:
    """Evaluate the segments at times k / hz (own clock) inside each segment."""
    ts, xs, ks, tr = [], [], [], []
    for k, s in enumerate(segs):
        t = np.arange(np.ceil(s.t0 * hz), np.floor(s.t1 * hz) + 1) / hz
        if len(t) == 0:
            continue
        ts.append(t)
        xs.append(s.spline(t))
        ks.append(np.full(len(t), k))
        tr.append(np.full(len(t), s.track_id))
    if not ts:
        return Samples(np.zeros(0), np.zeros((0, 2)), np.zeros(0, int), np.zeros(0, int))
    return Samples(np.concatenate(ts), np.concatenate(xs), np.concatenate(ks), np.concatenate(tr))


# ---------------------------------------------------------------- correspondences and scores
def sampson_signed(F: Array, xa: Array, xb: Array) -> Array:
    """Signed Sampson distance (px) of xa [N x 2] -> xb [N x 2] under x_b^T F x_a = 0."""
    Fa = xa @ F[:, :2].T + F[:, 2]
    Ftb = xb @ F[:2, :] + F[2, :]
    num = np.sum(xb * Fa[:, :2], axis=1) + Fa[:, 2]
    den = Fa[:, 0] ** 2 + Fa[:, 1] ** 2 + Ftb[:, 0] ** 2 + Ftb[:, 1] ** 2
    return num / np.sqrt(np.maximum(den, 1e-300))


def correspondences(sa: Samples, segs_b: list[Segment], rate: float, offset: float) -> tuple[Array, Array, Array]:
    """All (sample of a, segment of b) pairs where segment b exists at rate * t + offset.

    Returns (i [N] sample index, k [N] segment index of b, xb [N x 2] px of b)."""
    tb = rate * sa.t + offset
    ii, kk, xx = [], [], []
    for k, s in enumerate(segs_b):
        m = np.flatnonzero((tb >= s.t0) & (tb <= s.t1))
        if len(m):
            ii.append(m)
            kk.append(np.full(len(m), k))
            xx.append(s.spline(tb[m]))
    if not ii:
        return np.zeros(0, int), np.zeros(0, int), np.zeros((0, 2))
    return np.concatenate(ii), np.concatenate(kk), np.concatenate(xx)


def _support(xa: Array, xb: Array, cell: float) -> int:
    """Distinct occupied cells, the smaller of the two views (degeneracy-proof inlier count)."""
    if len(xa) == 0:
        return 0
    ca = np.unique(np.floor(xa / cell).astype(np.int64), axis=0)
    cb = np.unique(np.floor(xb / cell).astype(np.int64), axis=0)
    return int(min(len(ca), len(cb)))


def _distinct_cells(group: Array, cells: Array, n_groups: int) -> Array:
    """Number of distinct integer cells [N x 2] per group id [N] (< n_groups), [n_groups]: one
    1-D unique of a combined int64 key (unique rows of a stacked array are several times slower)."""
    if len(group) == 0:
        return np.zeros(n_groups, np.int64)
    c0, c1 = cells[:, 0] - cells[:, 0].min(), cells[:, 1] - cells[:, 1].min()
    ncell = (int(c0.max()) + 1) * (int(c1.max()) + 1)
    key = group.astype(np.int64) * ncell + c0 * (int(c1.max()) + 1) + c1
    u = np.unique(key)
    return np.bincount(u // ncell, minlength=n_groups)


def _support_grouped(group: Array, xa: Array, xb: Array, cell: float, n_groups: int) -> Array:
    """_support per group id (vectorised over the offsets of a grid)."""
    out = np.zeros(n_groups, int)
    if len(group) == 0:
        return out
    counts = []
    for x in (xa, xb):
        c = np.floor(x / cell).astype(np.int64)
        key = (group.astype(np.int64) << 40) + ((c[:, 0] + (1 << 19)) << 20) + (c[:, 1] + (1 << 19))
        u = np.unique(key)
        counts.append(np.bincount((u >> 40).astype(np.int64), minlength=n_groups))
    return np.minimum(*counts)


def _pair_support_grouped(group: Array, seg_a: Array, seg_b: Array, inl: Array, xa: Array, conf: SyncConf,
                          n_groups: int) -> Array:
    """Support per group (offset) counted over consistent segment pairs only, [n_groups].

    group, seg_a, seg_b, inl [N]: offset index, segment of a, segment of b and inlier flag of
    every tentative correspondence (all of them, not only the inliers); xa [N x 2] a's points.
    A (segment a, segment b) pair at an offset is consistent when at least score_pair_ratio of
    its overlapping samples and at least score_pair_min samples are inliers; it contributes the
    distinct cells (cell_px) of a's image covered by its inliers (a stopped object counts once).
    Chance inliers of many simultaneous tracks are scattered over many pairs, each mostly
    outliers, so they do not pile up as they do in a plain cell count."""
    out = np.zeros(n_groups, float)
    if len(group) == 0:
        return out
    nb = int(seg_b.max()) + 1
    na = int(seg_a.max()) + 1
    key = (group.astype(np.int64) * na + seg_a) * nb + seg_b
    uk, inv, tot = np.unique(key, return_inverse=True, return_counts=True)
    n_in = np.bincount(inv, weights=inl.astype(float), minlength=len(uk))
    good = (n_in >= conf.score_pair_min) & (n_in >= conf.score_pair_ratio * tot)
    m = inl & good[inv]
    if not m.any():
        return out
    cells = _distinct_cells(inv[m], np.floor(xa[m] / conf.cell_px).astype(np.int64), len(uk))
    np.add.at(out, uk // (na * nb), cells)
    return out


def model_distance(kind: str, M: Array, xa: Array, xb: Array) -> Array:
    """|Sampson| (kind "F") or transfer distance (kind "H") in px, [N]."""
    if kind == "F":
        return np.abs(sampson_signed(M, xa, xb))
    d = np.linalg.norm(transfer_error(M, xa, xb), axis=1)
    return np.where(np.isfinite(d), d, np.inf)


def _fit_model(kind: str, xa: Array, xb: Array, thr: float, iters: int, rng: np.random.Generator, max_points: int):
    """MAGSAC++ F or H on a (seeded) subset; returns (model or None, inlier mask over all points)."""
    n = len(xa)
    if n < (8 if kind == "F" else 6):
        return None, np.zeros(n, bool)
    idx = np.arange(n) if n <= max_points else np.sort(rng.choice(n, max_points, replace=False))
    cv2.setRNGSeed(int(rng.integers(1 << 30)))
    pa, pb = xa[idx].astype(np.float64), xb[idx].astype(np.float64)
    try:
        if kind == "F":
            M, _ = cv2.findFundamentalMat(pa, pb, cv2.USAC_MAGSAC, thr, 0.999, iters)
        else:
            M, _ = cv2.findHomography(pa, pb, cv2.USAC_MAGSAC, thr, maxIters=iters, confidence=0.999)
    except cv2.error:  # USAC asserts on some degenerate samples: no model at this offset
        return None, np.zeros(n, bool)
    if M is None or M.shape != (3, 3) or not np.all(np.isfinite(M)):
        return None, np.zeros(n, bool)
    return M, model_distance(kind, M, xa, xb) < thr


def _grid_correspondences(sa: Samples, segs_b: list[Segment], offsets: Array, rate: float, exact: bool = False,
                          min_rows: int = 0):
    """Every (sample of a, offset of an even grid) whose mapped time falls inside a segment of b,
    one segment of b at a time: yields (kb, i [N] sample index, j [N] offset index, xb [N x 2] px).
    exact: the same rows as `correspondences` at each offset (t0 <= rate t + o <= t1 tested on
    the mapped times themselves, not on the grid index). min_rows: drop the rows of every
    (offset, segment of a, segment of b) triple with fewer rows than this (before the spline is
    evaluated; the other rows and their order are unchanged)."""
    n = len(offsets)
    step = offsets[1] - offsets[0] if n > 1 else 1.0
    pad = 1 if exact else 0
    na = int(sa.seg.max()) + 1 if len(sa.seg) else 1  # segment groups of a (min_rows)
    for kb, s in enumerate(segs_b):
        # offsets for which sample i maps into s: t0 <= rate t_i + o <= t1
        lo = np.ceil((s.t0 - rate * sa.t - offsets[0]) / step - 1e-9).astype(int) - pad
        hi = np.floor((s.t1 - rate * sa.t - offsets[0]) / step + 1e-9).astype(int) + pad
        lo, hi = np.clip(lo, 0, n), np.clip(hi, -1, n - 1)
        cnt = np.maximum(hi - lo + 1, 0)
        if cnt.sum() == 0:
            continue
        i = np.repeat(np.arange(len(sa.t)), cnt)
        j = np.repeat(lo, cnt) + (np.arange(cnt.sum()) - np.repeat(np.cumsum(cnt) - cnt, cnt))
        tb = rate * sa.t[i] + offsets[j]
        if exact:
            m = (tb >= s.t0) & (tb <= s.t1)
            i, j, tb = i[m], j[m], tb[m]
            if len(i) == 0:
                continue
        if min_rows > 1:
            _, g_inv, g_cnt = np.unique(j.astype(np.int64) * na + sa.seg[i], return_inverse=True,
                                        return_counts=True)
            m = g_cnt[g_inv] >= min_rows
            if not m.all():
                i, j, tb = i[m], j[m], tb[m]
                if len(i) == 0:
                    continue
        yield kb, i, j, s.spline(tb)


def _stack_grid(parts: list) -> tuple[Array, Array, Array, Array]:
    """Concatenate _grid_correspondences' per-segment parts: (kb [N] segment of b, i [N] sample
    of a, j [N] offset index, xb [N x 2] px)."""
    kb = np.concatenate([np.full(len(p[1]), p[0]) for p in parts])
    i = np.concatenate([p[1] for p in parts])
    j = np.concatenate([p[2] for p in parts])
    xb = np.concatenate([p[3] for p in parts])
    return kb, i, j, xb


def _correspondences_per_offset(sa: Samples, segs_b: list[Segment], offsets: Array, rate: float, chunk: int = 16):
    """`correspondences` at every offset of an even grid, in the same row order, computed a chunk of
    offsets at a time (one spline evaluation per segment of b and chunk instead of per offset):
    yields (j, i [N], k [N], xb [N x 2]). 16 offsets per chunk were 2.5x faster than 48 on croatia's
    fine windows (smaller temporaries), 1.3x on its coarse grid."""
    for c0 in range(0, len(offsets), chunk):
        offs = offsets[c0:c0 + chunk]
        parts = list(_grid_correspondences(sa, segs_b, offs, rate, exact=True))
        if not parts:
            for jj in range(len(offs)):
                yield c0 + jj, np.zeros(0, int), np.zeros(0, int), np.zeros((0, 2))
            continue
        k, i, j, xb = _stack_grid(parts)
        # by offset, then segment of b, then sample (as correspondences); a stable sort of small
        # integers is a radix sort
        order = np.argsort(j.astype(np.int16 if len(offs) < (1 << 15) else np.int64), kind="stable")
        k, i, j, xb = k[order], i[order], j[order], xb[order]
        cuts = np.searchsorted(j, np.arange(len(offs) + 1))
        for jj in range(len(offs)):
            q = slice(cuts[jj], cuts[jj + 1])
            yield c0 + jj, i[q], k[q], xb[q]


def score_offsets(
    sa: Samples,
    segs_b: list[Segment],
    offsets: Array,
    rate: float,
    thr: float,
    conf: SyncConf,
    F: Array | None = None,
    rng: np.random.Generator | None = None,
    kind: str = "F",
    coarse: bool = False,
) -> tuple[Array, list]:
    """Support score for each offset (s). With a static F given, vectorised over the offsets;
    else a model of `kind` ("F" or "H", planar motion) is fitted by MAGSAC++ per offset.

    Returns (scores [len(offsets)], models per offset (the given F, or estimated / None))."""
    rng = rng or np.random.default_rng(conf.seed)
    offsets = np.asarray(offsets, float)
    n = len(offsets)
    if F is not None:
        groups, xas, xbs = [], [], []
        pair_sc = np.zeros(n)  # "pairs" score, summed over the segments of b (one at a time)
        for _, i, j, xb in _grid_correspondences(sa, segs_b, offsets, rate):
            ok = np.abs(sampson_signed(F, sa.xy[i], xb)) < thr
            if conf.score == "pairs":
                pair_sc += _pair_support_grouped(j, sa.seg[i], np.zeros(len(i), np.int64), ok, sa.xy[i], conf, n)
                continue
            groups.append(j[ok])
            xas.append(sa.xy[i[ok]])
            xbs.append(xb[ok])
        if conf.score == "pairs":
            return pair_sc, [F] * n
        if not groups:
            return np.zeros(n), [F] * n
        sc = _support_grouped(np.concatenate(groups), np.concatenate(xas), np.concatenate(xbs), conf.cell_px, n)
        return sc.astype(float), [F] * n
    scores = np.zeros(n)
    Ms: list = [None] * n
    for j, i, k, xb in _correspondences_per_offset(sa, segs_b, offsets, rate):
        if len(i) < 15:
            continue
        xa = sa.xy[i]
        its, npts = (conf.coarse_ransac_iters, conf.coarse_max_points) if coarse else (conf.ransac_iters, conf.max_points)
        if kind == "H" and len(i) > conf.pair_hyp_multiplicity * len(np.unique(i)):
            # many tracks of b per sample of a: point-level RANSAC starves; track-pair hypotheses
            nh = conf.pair_hyp_max // 2 if coarse else conf.pair_hyp_max
            M, inl = _pair_hypotheses_H(xa, xb, sa.seg[i] * (len(segs_b) + 1) + k, thr, rng, nh,
                                        npts * 4)
        else:
            M, inl = _fit_model(kind, xa, xb, thr, its, rng, npts)
        if M is None:
            continue
        if conf.score == "pairs":
            scores[j] = _pair_support_grouped(np.zeros(len(i), int), sa.seg[i], k, inl, xa, conf, 1)[0]
        else:
            scores[j] = _support(xa[inl], xb[inl], conf.cell_px)
        Ms[j] = M
    return scores, Ms


# ---------------------------------------------------------------- plane + parallax (static H, epipole unknown)
def parallax_F(e: Array, H: Array) -> Array:
    """Fundamental matrix [e_b]_x H of a static homography H (x_b ~ H x_a on its plane) and the
    epipole e_b [3] (homogeneous px of b): x_b^T F x_a = 0 for every point, on the plane or off it."""
    F = skew(np.asarray(e, float)) @ np.asarray(H, float)
    return F / np.linalg.norm(F)


def _epipole_columns(y0: Array, y1: Array, y2: Array, u: Array, v: Array, H: Array) -> tuple[Array, ...]:
    """_epipole_terms as nine 1-D arrays [N] (L0, L1, L2, Q0 ... Q5): contiguous columns are several
    times faster to build and to combine than the columns of stacked [N x 3] / [N x 6] arrays."""
    L = (y1 - y2 * v, y2 * u - y0, y0 * v - y1 * u)  # y x (u, v, 1)
    # -[y]_x rows 0, 1: (0, y2, -y1), (-y2, 0, y0); H^T [x_b]_x rows k = 0, 1:
    # (H1k - v H2k, u H2k - H0k, v H0k - u H1k)
    q0, q1, q2, q3, q4, q5 = y2 * y2, np.zeros(len(u)), -y0 * y2, y2 * y2, -y1 * y2, y0 * y0 + y1 * y1
    for k in range(2):
        a0 = H[1, k] - v * H[2, k]
        a1 = u * H[2, k] - H[0, k]
        a2 = v * H[0, k] - u * H[1, k]
        q0 += a0 * a0
        q1 += a0 * a1
        q2 += a0 * a2
        q3 += a1 * a1
        q4 += a1 * a2
        q5 += a2 * a2
    return (*L, q0, q1, q2, q3, q4, q5)


def _epipole_terms(y: Array, xb: Array, H: Array) -> tuple[Array, Array]:
    """Per-row terms of the Sampson distance under F = [e]_x H as functions of the epipole e:
    numerator x_b^T [e]_x H x_a = L . e and squared gradient norm e^T Q e (Q symmetric, stored as
    [N x 6]: q00 q01 q02 q11 q12 q22). y = H x_a [N x 3] (homogeneous, not dehomogenised), xb
    [N x 2] px of b. The epipolar line in b is e x y = -[y]_x e; in a, H^T (x_b x e) = H^T [x_b]_x e."""
    c = _epipole_columns(y[:, 0], y[:, 1], y[:, 2], xb[:, 0], xb[:, 1], H)
    return np.column_stack(c[:3]), np.column_stack(c[3:])


def _sampson_epipole_columns(e0: Array, e1: Array, e2: Array, c: tuple[Array, ...]) -> tuple[Array, Array]:
    """(numerator, squared gradient norm) of the Sampson distance per row under epipoles (e0, e1, e2)
    [N] each, from _epipole_columns c; |Sampson| = |num| / sqrt(den)."""
    L0, L1, L2, Q0, Q1, Q2, Q3, Q4, Q5 = c
    num = L0 * e0 + L1 * e1 + L2 * e2
    den = (Q0 * e0 * e0 + Q3 * e1 * e1 + Q5 * e2 * e2
           + 2.0 * (Q1 * e0 * e1 + Q2 * e0 * e2 + Q4 * e1 * e2))
    return num, den


def _sampson_epipole(E: Array, L: Array, Q: Array) -> Array:
    """|Sampson distance| (px) of rows under F_r = [E_r]_x H from _epipole_terms (L, Q) and the
    epipole E_r [N x 3] of each row; non-finite -> inf."""
    e0, e1, e2 = E[:, 0], E[:, 1], E[:, 2]
    num = L[:, 0] * e0 + L[:, 1] * e1 + L[:, 2] * e2
    den = (Q[:, 0] * e0 * e0 + Q[:, 3] * e1 * e1 + Q[:, 5] * e2 * e2
           + 2.0 * (Q[:, 1] * e0 * e1 + Q[:, 2] * e0 * e2 + Q[:, 4] * e1 * e2))
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.abs(num) / np.sqrt(den)
    return np.where(np.isfinite(d), d, np.inf)


def score_offsets_parallax(
    sa: Samples,
    segs_b: list[Segment],
    offsets: Array,
    rate: float,
    thr: float,
    conf: SyncConf,
    H: Array,
    n_hyp: int | None = None,
) -> tuple[Array, list]:
    """Support score per offset (s) under the plane + parallax model F = [e_b]_x H (static
    homography H known, only the 2-dof epipole e_b free), vectorised over the offsets.

    Every (segment a, segment b, offset) candidate pair with >= 2 score_pair_min samples proposes
    the epipole that fits its own samples best (least squares on the lines x_b x H x_a, which all
    pass through e_b); the n_hyp (default conf.parallax_hyp) pairs per offset with the most own inliers are scored on
    all correspondences of their offset with the "pairs" support (cells of consistent pairs). A
    chance pairing of two different objects does not have concurrent lines, so it neither proposes
    a consistent epipole nor agrees with one, unlike a free 7-dof F fitted to chance points.
    Returns (scores [len(offsets)], per offset the epipole [3] (homogeneous px of b) or None)."""
    offsets = np.asarray(offsets, float)
    n = len(offsets)
    # only candidate pairs with enough samples can ever count (score_pair_min inliers): the others'
    # rows are dropped per segment of b, before the splines are evaluated
    parts = list(_grid_correspondences(sa, segs_b, offsets, rate, min_rows=conf.score_pair_min))
    if not parts:
        return np.zeros(n), [None] * n
    kb, i, j, xb = _stack_grid(parts)
    del parts
    na, nb = int(sa.seg.max()) + 1, len(segs_b)
    uk, inv, tot = np.unique((j.astype(np.int64) * na + sa.seg[i]) * nb + kb, return_inverse=True, return_counts=True)
    ya_all = np.column_stack([sa.xy, np.ones(len(sa.t))]) @ H.T  # H x_a, homogeneous
    y0, y1, y2 = (np.ascontiguousarray(ya_all[:, q])[i] for q in range(3))
    u, v = np.ascontiguousarray(xb[:, 0]), np.ascontiguousarray(xb[:, 1])
    cols = tuple(np.empty(len(u)) for _ in range(9))
    for q0 in range(0, len(u), 1 << 16):  # in cache-sized chunks (the temporaries dominate otherwise)
        q = slice(q0, q0 + (1 << 16))
        for dst, src in zip(cols, _epipole_columns(y0[q], y1[q], y2[q], u[q], v[q], H)):
            dst[q] = src
    # per candidate pair: least-squares epipole from its lines (normalised coordinates)
    c = xb.mean(0)
    s = 1.0 / max(float(np.std(xb - c)), 1.0)
    un, vn = (u - c[0]) * s, (v - c[1]) * s
    with np.errstate(invalid="ignore", divide="ignore"):
        yn0, yn1 = (y0 / y2 - c[0]) * s, (y1 / y2 - c[1]) * s
    # (un, vn, 1) x (yn0, yn1, 1), non-finite -> 0
    ln = [np.where(np.isfinite(z), z, 0.0) for z in (vn - yn1, yn0 - un, un * yn1 - vn * yn0)]
    del un, vn, yn0, yn1
    big = tot >= 2 * conf.score_pair_min
    S = np.zeros((len(uk), 3, 3))
    for a_ in range(3):
        for b_ in range(a_, 3):
            S[:, a_, b_] = S[:, b_, a_] = np.bincount(inv, weights=ln[a_] * ln[b_], minlength=len(uk))
    del ln
    e_n = np.full((len(uk), 3), np.nan)
    if big.any():
        e_n[big] = np.linalg.eigh(S[big])[1][:, :, 0]
    Tinv = np.array([[1 / s, 0, c[0]], [0, 1 / s, c[1]], [0, 0, 1.0]])
    e_px = e_n @ Tinv.T  # normalised -> homogeneous px of b
    e_px /= np.linalg.norm(e_px, axis=1, keepdims=True)
    # own inliers of each pair under its own epipole, then the best pairs per offset propose
    num, den = _sampson_epipole_columns(*(np.ascontiguousarray(e_px[:, q])[inv] for q in range(3)), cols)
    with np.errstate(invalid="ignore", divide="ignore"):
        d_own = np.abs(num) / np.sqrt(den)
    n_own = np.bincount(inv, weights=(d_own < thr).astype(float), minlength=len(uk))
    del num, den, d_own
    cand = big & (n_own >= conf.score_pair_ratio * tot) & (n_own >= 2 * conf.score_pair_min)
    pj = uk // (na * nb)
    ci = np.flatnonzero(cand)
    ci = ci[np.lexsort((-n_own[ci], pj[ci]))]
    rank = np.arange(len(ci)) - np.searchsorted(pj[ci], pj[ci])
    n_hyp = conf.parallax_hyp if n_hyp is None else n_hyp
    ci = ci[rank < n_hyp]
    rank = rank[rank < n_hyp]
    M = int(rank.max()) + 1 if len(rank) else 0
    E = np.full((n, max(M, 1), 3), np.nan)
    E[pj[ci], rank] = e_px[ci]
    scores = np.zeros(n)
    best = np.full(n, -1)
    if M == 0:
        return scores, [None] * n
    # rows ordered by their offset's number of hypotheses (descending): hypothesis m applies to a
    # prefix of the rows (no masked copies); (pair, cell) ids once, so that each hypothesis counts
    # distinct cells per pair without a sort
    n_hyp_off = np.bincount(pj[ci], minlength=n)
    order = np.argsort(-n_hyp_off[j], kind="stable")
    j, inv = j[order], inv[order]
    cols = tuple(z[order] for z in cols)
    n_rows = np.searchsorted(-n_hyp_off[j], -np.arange(M), side="left")  # rows whose offset has > m hypotheses
    cells = np.floor(sa.xy[i[order]] / conf.cell_px).astype(np.int64)
    c0_, c1_ = cells[:, 0] - cells[:, 0].min(), cells[:, 1] - cells[:, 1].min()
    ncell = (int(c0_.max()) + 1) * (int(c1_.max()) + 1)
    pc_key, pc_id = np.unique(inv.astype(np.int64) * ncell + c0_ * (int(c1_.max()) + 1) + c1_, return_inverse=True)
    pc_pair = pc_key // ncell
    del cells, c0_, c1_, order
    thr2 = float(thr) ** 2
    for m in range(M):
        q = slice(0, int(n_rows[m]))
        Er = E[:, m][j[q]]
        num, den = _sampson_epipole_columns(Er[:, 0], Er[:, 1], Er[:, 2], tuple(z[q] for z in cols))
        ok = num * num < thr2 * den  # |Sampson| < thr (den = 0 or NaN: not an inlier)
        n_in = np.bincount(inv[q][ok], minlength=len(uk))
        good = (n_in >= conf.score_pair_min) & (n_in >= conf.score_pair_ratio * tot)
        mm = np.flatnonzero(ok)
        mm = mm[good[inv[mm]]]
        if len(mm) == 0:
            continue
        hit = np.zeros(len(pc_key), bool)
        hit[pc_id[mm]] = True
        per_pair = np.bincount(pc_pair[hit], minlength=len(uk))
        sc = np.bincount(pj, weights=per_pair, minlength=n)
        better = sc > scores
        scores[better], best[better] = sc[better], m
    eps = [E[q, best[q]] if best[q] >= 0 else None for q in range(n)]
    return scores, eps


def _pair_hypotheses_H(xa: Array, xb: Array, pair_id: Array, thr: float, rng: np.random.Generator, max_hyp: int,
                       max_eval: int = 2000):
    """Homographies from one or two candidate track pairs (least squares on their points), the one
    with the most inliers over all correspondences; (H or None, inlier mask). Robust when each
    sample of a has many candidate tracks in b (inlier fraction ~ 1 / candidates)."""
    ids, inv, counts = np.unique(pair_id, return_inverse=True, return_counts=True)
    big = np.flatnonzero(counts >= 8)
    if len(big) == 0:
        return None, np.zeros(len(xa), bool)
    order = big[np.argsort(-counts[big], kind="stable")]
    hyps = [(g,) for g in order[: max_hyp // 2]]
    if len(order) > 1:
        for _ in range(max_hyp - len(hyps)):
            g1, g2 = rng.choice(order, 2, replace=False)
            hyps.append((g1, g2))
    by_id = np.argsort(inv, kind="stable")  # sample indices grouped by pair id
    start = np.cumsum(counts) - counts
    ev = np.arange(len(xa)) if len(xa) <= max_eval else np.sort(rng.choice(len(xa), max_eval, replace=False))
    xa_e, xb_e = xa[ev], xb[ev]
    sets = [np.concatenate([by_id[start[g]:start[g] + counts[g]][:: max(1, counts[g] // 25)] for g in h]) for h in hyps]
    sets = [q for q in sets if len(q) >= 8]
    if not sets:
        return None, np.zeros(len(xa), bool)
    Hs, ok = homographies_dlt([xa[q] for q in sets], [xb[q] for q in sets])
    if not ok.any():
        return None, np.zeros(len(xa), bool)
    Hs = Hs[ok]
    h = xa_e @ Hs[:, :, :2].transpose(0, 2, 1) + Hs[:, None, :, 2]  # [K x E x 3], as apply_homography
    with np.errstate(divide="ignore", invalid="ignore"):
        dist = np.linalg.norm(xb_e[None] - h[:, :, :2] / h[:, :, 2:3], axis=2)
    nin = (dist < thr).sum(1)  # non-finite: not an inlier
    kb = int(np.argmax(nin))  # the first hypothesis with the most inliers
    if nin[kb] == 0:
        return None, np.zeros(len(xa), bool)
    best = Hs[kb]
    inl = model_distance("H", best, xa, xb) < thr
    H2 = homography_dlt(xa[inl], xb[inl])  # polish on all inliers
    if H2 is not None:
        inl2 = model_distance("H", H2, xa, xb) < thr
        if inl2.sum() >= inl.sum():
            best, inl = H2, inl2
    return best, inl


def homographies_dlt(xas: list[Array], xbs: list[Array]) -> tuple[Array, Array]:
    """homography_dlt of K point sets at once (one batched SVD; sets zero-padded to the longest,
    zero rows leave the solution unchanged): (H [K x 3 x 3] normalised H[2, 2] = 1, valid [K])."""
    K = len(xas)
    n = np.array([len(x) for x in xas])
    P = int(n.max()) if K else 0
    out = np.full((K, 3, 3), np.nan)
    valid = n >= 4
    if not valid.any():
        return out, np.zeros(K, bool)
    m = np.arange(P)[None, :] < n[:, None]  # [K x P]
    A_, B_ = np.zeros((K, P, 2)), np.zeros((K, P, 2))
    for q, (a, b) in enumerate(zip(xas, xbs)):
        A_[q, :len(a)], B_[q, :len(b)] = a, b
    nn = np.maximum(n, 1)[:, None]

    def norm(X):  # Hartley normalisation per set: centre c, scale s
        c = X.sum(1) / nn
        r = np.linalg.norm(X - c[:, None], axis=2) * m
        s = np.sqrt(2) / np.maximum(r.sum(1) / nn[:, 0], 1e-9)
        return (X - c[:, None]) * s[:, None, None] * m[:, :, None], c, s

    a, ca, sa_ = norm(A_)
    b, cb, sb = norm(B_)
    z, o = np.zeros((K, P)), m.astype(float)
    A = np.concatenate([
        np.stack([-a[..., 0], -a[..., 1], -o, z, z, z, b[..., 0] * a[..., 0], b[..., 0] * a[..., 1], b[..., 0] * o], -1),
        np.stack([z, z, z, -a[..., 0], -a[..., 1], -o, b[..., 1] * a[..., 0], b[..., 1] * a[..., 1], b[..., 1] * o], -1),
    ], axis=1)
    _, S, Vt = np.linalg.svd(A, full_matrices=False)
    valid &= S[:, -2] >= 1e-9 * S[:, 0]
    Hn = Vt[:, -1].reshape(K, 3, 3)
    Ta = np.zeros((K, 3, 3))
    Ta[:, 0, 0] = Ta[:, 1, 1] = sa_
    Ta[:, 0, 2], Ta[:, 1, 2], Ta[:, 2, 2] = -sa_ * ca[:, 0], -sa_ * ca[:, 1], 1.0
    Tbi = np.zeros((K, 3, 3))  # inverse of b's normalisation
    Tbi[:, 0, 0] = Tbi[:, 1, 1] = 1.0 / sb
    Tbi[:, 0, 2], Tbi[:, 1, 2], Tbi[:, 2, 2] = cb[:, 0], cb[:, 1], 1.0
    H = Tbi @ Hn @ Ta
    h22 = H[:, 2, 2]
    valid &= (np.abs(h22) > 1e-12) & np.all(np.isfinite(H), axis=(1, 2))
    out[valid] = H[valid] / h22[valid, None, None]
    return out, valid


def homography_dlt(xa: Array, xb: Array) -> Array | None:
    """Normalised DLT homography x_b ~ H x_a from >= 4 points [N x 2]; None if degenerate."""
    if len(xa) < 4:
        return None
    Ta, Tb = _hartley(xa), _hartley(xb)
    a = xa @ Ta[:2, :2].T + Ta[:2, 2]
    b = xb @ Tb[:2, :2].T + Tb[:2, 2]
    z, o = np.zeros(len(a)), np.ones(len(a))
    A = np.concatenate([
        np.column_stack([-a[:, 0], -a[:, 1], -o, z, z, z, b[:, 0] * a[:, 0], b[:, 0] * a[:, 1], b[:, 0]]),
        np.column_stack([z, z, z, -a[:, 0], -a[:, 1], -o, b[:, 1] * a[:, 0], b[:, 1] * a[:, 1], b[:, 1]]),
    ])
    _, S, Vt = np.linalg.svd(A, full_matrices=False)
    if S[-2] < 1e-9 * S[0]:
        return None
    H = np.linalg.inv(Tb) @ Vt[-1].reshape(3, 3) @ Ta
    return H / H[2, 2] if abs(H[2, 2]) > 1e-12 and np.all(np.isfinite(H)) else None


def _peaks(offsets: Array, scores: Array, n: int, nms: float) -> list[int]:
    order = np.argsort(-scores, kind="stable")
    keep: list[int] = []
    for j in order:
        if scores[j] <= 0 or len(keep) >= n:
            break
        if all(abs(offsets[j] - offsets[k]) > nms for k in keep):
            keep.append(int(j))
    return keep


# ---------------------------------------------------------------- refinement
def _hartley(x: Array) -> Array:
    c = x.mean(0)
    s = np.sqrt(2) / max(np.mean(np.linalg.norm(x - c, axis=1)), 1e-9)
    return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])


def _rank2(F: Array) -> Array:
    U, S, Vt = np.linalg.svd(F)
    F = U @ np.diag([S[0], S[1], 0.0]) @ Vt
    return F / np.linalg.norm(F)


def _associate(sa: Samples, segs_b: list[Segment], rate: float, offset: float, M: Array, kind: str = "F",
               allowed: set[tuple[int, int]] | None = None):
    """Best segment of b per sample of a (smallest model distance; ties: the first in
    `correspondences` order): (i, k, xb, d), one row per sample, ascending i.

    allowed: optional set of (track_a, track_b) pairs to which the association is restricted (only
    the samples of their tracks of a and the segments of their tracks of b are interpolated)."""
    if allowed is not None:
        ta_ok = np.array(sorted({int(x) for x, _ in allowed}), np.int64)
        tb_ok = {int(y) for _, y in allowed}
        ia = np.flatnonzero(np.isin(sa.track, ta_ok))
        kb = [kk for kk, s in enumerate(segs_b) if s.track_id in tb_ok]
        sub = Samples(sa.t[ia], sa.xy[ia], sa.seg[ia], sa.track[ia])
        i, k, xb = correspondences(sub, [segs_b[kk] for kk in kb], rate, offset)
        i, k = ia[i], np.asarray(kb, int)[k] if len(k) else k
        if len(i):
            tb = np.array([s.track_id for s in segs_b], np.int64)[k]
            ok_keys = np.array([(int(x) << 32) + int(y) for x, y in allowed], np.int64)
            keep = np.isin((sa.track[i].astype(np.int64) << 32) + tb, ok_keys)
            i, k, xb = i[keep], k[keep], xb[keep]
    else:
        i, k, xb = correspondences(sa, segs_b, rate, offset)
    if len(i) == 0:
        return i, k, xb, np.zeros(0)
    d = model_distance(kind, M, sa.xy[i], xb)
    d = np.where(np.isnan(d), np.inf, d)
    best = np.full(len(sa.t), np.inf)
    np.minimum.at(best, i, d)
    cand = np.flatnonzero(d == best[i])
    _, first = np.unique(i[cand], return_index=True)  # first row per sample among its minima
    sel = cand[first]
    return i[sel], k[sel], xb[sel], d[sel]


def refine(
    sa: Samples,
    segs_b: list[Segment],
    rate: float,
    offset: float,
    M: Array,
    conf: SyncConf,
    fix_model: bool,
    kind: str = "F",
    allowed: set[tuple[int, int]] | None = None,
    H: Array | None = None,
) -> dict:
    """Robust joint refinement of (rate, offset[, model]) on spline-interpolated correspondences.

    kind "F": signed Sampson residuals; kind "H": 2D transfer residuals (planar motion); kind "P":
    plane + parallax, M is the epipole e_b [3] and F = [e_b]_x H with the static H given
    (Sampson residuals, 2-dof model).
    Alternates re-association (best segment of b per sample of a) with soft-L1 least squares.
    Returns dict rate, offset, model, cov ([2 x 2] of rate, offset), sigma_px, n_inliers and
    per associated sample i, k, d."""
    thr = conf.inlier_px
    M = M / np.linalg.norm(M)
    cov = np.full((2, 2), np.nan)
    sigma = np.nan
    gate = 2.0 * thr

    def assoc(M, rate, offset):
        if kind == "P":
            return _associate(sa, segs_b, rate, offset, parallax_F(M, H), "F", allowed)
        return _associate(sa, segs_b, rate, offset, M, kind, allowed)

    for _ in range(conf.refine_iters):
        i, k, xb, d = assoc(M, rate, offset)
        inl = d < gate
        if inl.sum() < 8:
            break
        i, k, xbi = i[inl], k[inl], xb[inl]
        if len(i) > conf.refine_max_samples:  # even subset: the fit's cost grows with the samples
            sub = np.linspace(0, len(i) - 1, conf.refine_max_samples).astype(int)
            i, k, xbi = i[sub], k[sub], xbi[sub]
        xa = sa.xy[i]
        ta = sa.t[i]
        Ta, Tb = _hartley(xa), _hartley(xbi)
        if kind == "P":
            Mn = np.eye(3)
        else:
            Mn = np.linalg.inv(Tb).T @ M @ np.linalg.inv(Ta) if kind == "F" else Tb @ M @ np.linalg.inv(Ta)
            Mn /= np.linalg.norm(Mn)
        uk, inv = np.unique(k, return_inverse=True)
        by_seg = np.argsort(inv, kind="stable")  # rows of each segment of b: by_seg[cut[n]:cut[n + 1]]
        cut = np.searchsorted(inv[by_seg], np.arange(len(uk) + 1))

        def xb_at(p, ta=ta, uk=uk, by_seg=by_seg, cut=cut):
            tb = p[0] * ta + p[1]
            out = np.empty((len(ta), 2))
            for n_, kk in enumerate(uk):
                m = by_seg[cut[n_]:cut[n_ + 1]]
                sg = segs_b[kk]
                out[m] = sg.spline(np.clip(tb[m], sg.t0, sg.t1))
            return out

        U0, S0, V0t = np.linalg.svd(Mn)
        U0 = U0 * np.sign(np.linalg.det(U0))
        V0t = V0t * np.sign(np.linalg.det(V0t))
        s0 = np.log(max(S0[1] / S0[0], 1e-9))

        def Mof(p, Ta=Ta, Tb=Tb, U0=U0, V0t=V0t):
            if fix_model:
                return parallax_F(M, H) if kind == "P" else M
            if kind == "P":
                return parallax_F(p[2:5], H)
            if kind == "F":  # rank 2 by construction: (R_u U0) diag(1, e^s, 0) (R_v V0)^T
                Fn_ = (
                    Rotation.from_rotvec(p[2:5]).as_matrix() @ U0 @ np.diag([1.0, np.exp(p[8]), 0.0])
                    @ V0t @ Rotation.from_rotvec(p[5:8]).as_matrix().T
                )
                return Tb.T @ Fn_ @ Ta
            return np.linalg.inv(Tb) @ p[2:].reshape(3, 3) @ Ta

        def res(p, xa=xa):
            if kind in ("F", "P"):
                r = sampson_signed(Mof(p), xa, xb_at(p))
            else:
                r = transfer_error(Mof(p), xa, xb_at(p)).ravel()
            r = np.where(np.isfinite(r), r, 1e3)
            if fix_model or kind == "F":
                return r
            return np.r_[r, 1e3 * (np.sum(p[2:] ** 2) - 1.0)]

        if fix_model:
            p0 = np.r_[rate, offset]
        elif kind == "P":
            p0 = np.r_[rate, offset, M / np.linalg.norm(M)]
        elif kind == "F":
            p0 = np.r_[rate, offset, np.zeros(6), s0]
        else:
            p0 = np.r_[rate, offset, Mn.ravel()]
        if conf.refine_rate:
            sol = least_squares(res, p0, loss="cauchy", f_scale=gate / 4, x_scale="jac")
            p, J = sol.x, sol.jac
        else:
            sol = least_squares(lambda q: res(np.r_[rate, q]), p0[1:], loss="cauchy", f_scale=gate / 4, x_scale="jac")
            p = np.r_[rate, sol.x]
            J = np.column_stack([np.zeros(len(sol.fun)), sol.jac])
        nres = len(xa) * (2 if kind == "H" else 1)
        r = res(p)[:nres]
        good = np.abs(r) < thr
        sigma = 1.4826 * np.median(np.abs(r[good])) if good.sum() > 8 else np.nan
        Jg = J[:nres][good]
        C = np.linalg.pinv(Jg.T @ Jg) * sigma**2
        cov = C[:2, :2]
        moved = abs(p[1] - offset) + abs(p[0] - rate) * max(float(np.abs(sa.t).max()), 1.0)
        rate, offset = float(p[0]), float(p[1])
        if not fix_model and kind == "P":
            M = p[2:5] / np.linalg.norm(p[2:5])
        elif not fix_model:
            M = Mof(p)
            M = _rank2(M) if kind == "F" else M / np.linalg.norm(M)
        if np.isfinite(sigma):
            gate = float(np.clip(4.0 * sigma, 0.5, 2.0 * thr))
        if moved < 1e-5:
            break
    i, k, xb, d = assoc(M, rate, offset)
    return dict(rate=rate, offset=offset, model=M, cov=cov, sigma_px=sigma, i=i, k=k, d=d,
                n_inliers=int((d < thr).sum()), F=parallax_F(M, H) if kind == "P" else (M if kind == "F" else None))


def epipolar_motion(sa: Samples, segs_b: list[Segment], rate: float, offset: float, F: Array,
                    conf: SyncConf) -> dict:
    """How much the time offset moves points off their epipolar lines, at a candidate mapping.

    Each sample of a is associated with its best segment of b under F (inliers within inlier_px);
    for those, the velocity of b's spline at the mapped time is split into the component across
    the epipolar line F x_a (the only one an epipolar score can see: an offset error dt moves the
    point |v_across| dt off its line) and the one along it. Objects moving parallel to the
    baseline (ships along a quay filmed from the quay) stay on their epipolar lines: no F, however
    good, fixes the offset. Returns n (associated inlier samples), median speed along / across
    (px/s), across_share (median |v_across| / |v|) and across_rms (px/s): a 1 s offset error
    moves points by across_rms px in rms. NaN when nothing is associated."""
    i, k, xb, d = _associate(sa, segs_b, rate, offset, F, "F")
    m = d < conf.inlier_px
    out = dict(n=int(m.sum()), along_px_s=float("nan"), across_px_s=float("nan"), across_share=float("nan"),
               across_rms_px_s=float("nan"))
    if m.sum() < 8:
        return out
    i, k = i[m], k[m]
    tb = rate * sa.t[i] + offset
    v = np.empty((len(i), 2))
    for kk in np.unique(k):
        q = k == kk
        v[q] = segs_b[kk].spline.derivative()(tb[q])
    ln = np.column_stack([sa.xy[i], np.ones(len(i))]) @ F.T  # epipolar lines in b
    n = ln[:, :2] / np.maximum(np.linalg.norm(ln[:, :2], axis=1, keepdims=True), 1e-300)
    across = np.abs(np.sum(v * n, axis=1))
    speed = np.linalg.norm(v, axis=1)
    along = np.sqrt(np.maximum(speed**2 - across**2, 0.0))
    return dict(n=int(len(i)), along_px_s=float(np.median(along)), across_px_s=float(np.median(across)),
                across_share=float(np.median(across / np.maximum(speed, 1e-9))),
                across_rms_px_s=float(np.sqrt(np.mean(across**2))))


MEDIAN_OVER_SIGMA = {1: 0.6745, 2: 1.1774}  # median |r| / sigma of Gaussian residuals: 1-D (Sampson), 2-D norm (transfer)


def pair_median_max(conf: SyncConf, sigma_px: float, residual_dims: int = 2) -> float:
    """Largest median residual (px) of an associated track pair: pair_median_sigmas * sigma_px for
    the 2-D transfer distance (H, sigma per component), the same multiple of the Gaussian expected
    median for the 1-D Sampson distance (F, plane + parallax): 0.6745 / 1.1774 of it; at least 0.5 px;
    conf.inlier_px when sigma_px is not finite."""
    if not np.isfinite(sigma_px):
        return conf.inlier_px
    scale = MEDIAN_OVER_SIGMA[residual_dims] / MEDIAN_OVER_SIGMA[2]
    return max(conf.pair_median_sigmas * scale * sigma_px, 0.5)


def track_pairs(sa: Samples, segs_b: list[Segment], i: Array, k: Array, d: Array, conf: SyncConf,
                sigma_px: float = float("nan")) -> list[dict]:
    """Associated track pairs (track_a, track_b) from per-sample associations (best b per sample).

    A pair is kept when it has >= min_pair_inliers inlier samples, an inlier fraction >=
    min_pair_ratio over its samples, a median residual <= pair_median_max(conf, sigma_px)
    (sigma_px: residual scale of the fit; the bound of 2-D transfer distances: the median of a
    chance pairing that fits within the inlier threshold is not that of Gaussian noise; the
    1-D bound of Sampson residuals is applied to the reported pairs, reported_pairs), and, greedily by inlier count, neither of its
    tracks is already paired with another track over an overlapping time interval (one object
    per track at any time; sequential fragments of one object are allowed).
    Returns rows sorted by inlier count: track_a, track_b, n_samples, n_inliers, inlier_ratio,
    share_of_track_a, median_px, t_a (interval on a's clock, s)."""
    if len(i) == 0:
        return []
    ta, tb = sa.track[i], np.array([segs_b[kk].track_id for kk in k])
    df = pd.DataFrame({"a": ta, "b": tb, "d": d, "t": sa.t[i], "inl": d < conf.inlier_px})
    med_max = pair_median_max(conf, sigma_px)
    cand = []
    for (a, b), g in df.groupby(["a", "b"], sort=True):
        n_inl = int(g.inl.sum())
        ratio = n_inl / max(len(g), 1)
        med = float(np.median(g.d[g.inl])) if n_inl else float("nan")
        if n_inl >= conf.min_pair_inliers and ratio >= conf.min_pair_ratio and med <= med_max:
            gi = g[g.inl]
            cand.append(
                dict(
                    track_a=int(a),
                    track_b=int(b),
                    n_samples=int(len(g)),
                    n_inliers=n_inl,
                    inlier_ratio=float(ratio),
                    share_of_track_a=float(n_inl / max(int((df.a == a).sum()), 1)),
                    median_px=med,
                    t_a=[float(gi.t.min()), float(gi.t.max())],
                )
            )
    cand.sort(key=lambda r: (-r["n_inliers"], r["track_a"], r["track_b"]))
    rows: list[dict] = []
    for c in cand:
        lo, hi = c["t_a"]
        clash = any(
            (r["track_a"] == c["track_a"]) != (r["track_b"] == c["track_b"]) and r["t_a"][0] < hi and lo < r["t_a"][1]
            for r in rows
        )
        if not clash:
            rows.append(c)
    return rows


def reported_pairs(pairs: list[dict], conf: SyncConf, sigma_px: float, residual_dims: int) -> list[dict]:
    """The associated track pairs (track_pairs rows) that are reported: median residual <=
    pair_median_max(conf, sigma_px, residual_dims) for the model's residual kind (1: Sampson
    distances of F / plane + parallax, 2: transfer distances of H). The association rounds of
    sync_pair constrain the robust refinement with the lenient 2-D test (a few chance pairings cost
    the soft-L1 fit little, dropping true pairs costs data); a reported pair claims one object, and
    a chance pairing of two slow objects near the same epipolar line fits within the inlier
    threshold with a median residual larger than Gaussian noise gives (timesq: 9 of the 18 false
    pairs above 1.72 sigma, 7 of the 149 true ones)."""
    med_max = pair_median_max(conf, sigma_px, residual_dims)
    return [p for p in pairs if p["median_px"] <= med_max]


def _search(sa_c: Samples, sa: Samples, segs_b: list[Segment], offs: Array, rate: float, conf: SyncConf,
            F: Array | None, rng: np.random.Generator, kind: str, H: Array | None = None) -> dict:
    """Coarse score curve over offs, then a fine search around the best peaks (kind "P": plane +
    parallax with the static homography H, score_offsets_parallax)."""
    def score(smp, o, thr, coarse):
        if kind == "P":
            return score_offsets_parallax(smp, segs_b, o, rate, thr, conf, H,
                                          conf.parallax_hyp if coarse else conf.parallax_hyp_fine)
        return score_offsets(smp, segs_b, o, rate, thr, conf, F, rng, kind, coarse=coarse)

    c0 = time.process_time()
    sc, _ = score(sa_c, offs, conf.coarse_inlier_px, True)
    c1 = time.process_time()
    hill_s = float("nan")
    if kind == "P":
        sa = subsample(sa, conf.parallax_fine_samples)
        # slow objects (ships) make one broad hill of support around the true offset; its flanks
        # are not alternative offsets: rivals are peaks outside the hill (the contiguous offsets
        # around the best with >= peak_hill_share of its coarse score)
        jb = int(np.argmax(sc))
        on = sc >= conf.peak_hill_share * sc[jb]
        lo_, hi_ = jb, jb
        while lo_ > 0 and on[lo_ - 1]:
            lo_ -= 1
        while hi_ < len(sc) - 1 and on[hi_ + 1]:
            hi_ += 1
        hill_s = float(offs[hi_] - offs[lo_])
        rest = sc.copy()
        rest[lo_:hi_ + 1] = 0.0
        peaks = [jb] + _peaks(offs, rest, conf.n_peaks - 1, conf.peak_nms_s)
        # a flat curve fails whatever the fine scores: best and first rival only
        peaks = peaks[:2] if hill_s > conf.max_hill_s else peaks[:conf.parallax_fine_peaks]
    else:
        peaks = _peaks(offs, sc, conf.n_peaks, conf.peak_nms_s)
    fine = []
    for j in peaks:
        # two stages: fine_coarsen x fine_step_s over +-1.5 coarse steps, then fine_step_s around the best
        st = conf.fine_step_s * max(int(conf.fine_coarsen), 1)
        o = offs[j] + np.arange(-1.5 * conf.coarse_step_s, 1.5 * conf.coarse_step_s + 1e-9, st)
        s2, Ms = score(sa, o, conf.inlier_px, False)
        b = int(np.argmax(s2))
        if st > conf.fine_step_s:
            h = int(round(st / conf.fine_step_s)) - 1
            o3 = o[b] + np.arange(-h, h + 1) * conf.fine_step_s  # an even grid (the vectorised scores need one)
            s3, M3 = score(sa, o3, conf.inlier_px, False)
            o, s2, Ms = np.r_[o, o3], np.r_[s2, s3], list(Ms) + list(M3)
            b = int(np.argmax(s2))
        fine.append((float(s2[b]), float(o[b]), Ms[b]))
    fine.sort(key=lambda x: -x[0])
    if not fine:
        fine = [(0.0, float("nan"), None)]
    # a rival's fine search can climb the flank of the best peak (its window ends next to it):
    # peaks closer than peak_nms_s after the fine search are one peak, as before it
    rivals = [f for f in fine[1:] if not abs(f[1] - fine[0][1]) <= conf.peak_nms_s]
    second = rivals[0] if rivals else (0.0, float("nan"), None)
    return dict(
        coarse=sc,
        peak_score=fine[0][0],
        offset_s=fine[0][1],
        M=fine[0][2],
        second_peak_score=second[0],
        second_offset_s=second[1],
        peak_ratio=fine[0][0] / max(second[0], 1.0),
        coarse_peaks_s=[float(offs[j]) for j in peaks],
        hill_width_s=hill_s,
        cpu_s=dict(coarse=c1 - c0, fine=time.process_time() - c1),
    )


# ---------------------------------------------------------------- one pair
def model_order(conf: SyncConf) -> list[str]:
    """The trajectory models of conf.models in search order: the most constrained first (H, planar
    motion: point to point, then F: point to line). Planar motion satisfies every F = [e]_x H and a
    free F also fits chance pairings, so once H has a good (distinct) peak, F cannot have a more
    distinct one and is not searched (conf.stop_at_good_model)."""
    rank = {"H": 0, "F": 1}
    return sorted(conf.models, key=lambda m: rank.get(m, 2))


def _failed(reason: str, base: dict) -> dict:
    log.warning("sync %s__%s failed: %s", base.get("camera_a"), base.get("camera_b"), reason)
    return base | {"status": "failed", "reason": reason}


CANDIDATE_KEYS = ("status", "reason", "a", "b", "sigma_a", "sigma_b", "rate", "offset_s", "tau_mid_a", "sigma_rate",
                  "sigma_offset_s", "alpha_a", "beta_a", "alpha_b", "beta_b", "sigma_beta_b_s", "peak_ratio",
                  "peak_score", "second_peak_score", "model", "n_inliers", "residual_px", "rate_held_nominal",
                  "track_pairs")


def _with_candidate(ambiguous: dict | None, rec: dict) -> dict:
    """An ambiguous pair (ambiguous: its failed record) keeps that record unchanged and gains
    `candidate`: its refined best peak (rec; status "unreliable", or "failed" when the refinement
    failed), for the multi-camera solve to accept only when it closes cycles (solve_cameras).
    Without ambiguity rec itself."""
    if ambiguous is None:
        return rec
    cand = {k: rec[k] for k in CANDIDATE_KEYS if k in rec}
    if rec["status"] == "unreliable":
        log.info("sync %s__%s: candidate frame_b = %.6f frame_a + %.3f (peak ratio %.2f), for the cycle check",
                 rec["camera_a"], rec["camera_b"], rec["a"], rec["b"], rec["peak_ratio"])
    return ambiguous | {"candidate": cand}


def sync_pair(
    tracks_a: pd.DataFrame,
    tracks_b: pd.DataFrame,
    fps_a: float,
    fps_b: float,
    conf: SyncConf = SyncConf(),
    F: Array | None = None,
    undistort_a: Callable[[Array], Array] | None = None,
    undistort_b: Callable[[Array], Array] | None = None,
    names: tuple[str, str] = ("a", "b"),
    H_static: Array | None = None,
) -> dict:
    """Synchronise camera b to camera a from their 2D tracks (schemas.TRACKS tables).

    fps_*: nominal frame rates; F: static fundamental matrix (x_b^T F x_a = 0 on the track
    pixels, after undistort_* when given) or None to estimate it from the trajectories.
    H_static: homography x_b ~ H x_a of the static scene (planar or distant, same pixels) or
    None; when given (and conf.parallax) and no static F is good, the plane + parallax model
    F = [e_b]_x H_static (only the epipole free) is searched before the free trajectory models.
    Returns the sync record (see module docstring; keys a, b, alpha_*, beta_*, sigma_*,
    track_pairs, score_curve, status, reason; `candidate` for an ambiguous pair). Deterministic
    for a given conf.seed. An ambiguous pair whose candidate refinement breaks down numerically
    (a wrong peak can diverge) keeps its failed record, with a failed candidate that says why.
    """
    t_start = time.perf_counter()
    rng = np.random.default_rng(conf.seed)
    base = dict(
        camera_a=names[0],
        camera_b=names[1],
        fps_a=float(fps_a),
        fps_b=float(fps_b),
        convention=(
            "pair mapping frame_b = a * frame_a + b; with camera a as reference "
            "t = alpha * frame + beta (alpha_a = 1/fps_a, beta_a = 0)"
        ),
        F_source="static" if F is not None else "trajectories",
        static_F_given=F is not None,
        static_H_given=H_static is not None,
        conf=asdict(conf),
        track_pairs=[],
        score_curve={"offset_s": [], "score": []},
    )
    segs_a = fit_segments(tracks_a, fps_a, conf, undistort_a)
    segs_b = fit_segments(tracks_b, fps_b, conf, undistort_b)
    dur_a = sum(s.t1 - s.t0 for s in segs_a)
    dur_b = sum(s.t1 - s.t0 for s in segs_b)
    base |= dict(n_segments_a=len(segs_a), n_segments_b=len(segs_b), track_s_a=dur_a, track_s_b=dur_b)
    if not segs_a or not segs_b:
        which = names[0] if not segs_a else names[1]
        return _failed(f"no usable track (>= {conf.min_track_s} s) in camera {which}", base)
    sa = sample_segments(segs_a, conf.sample_hz)
    sa_c = subsample(sa, conf.coarse_max_samples)  # the coarse grid sees an even subset
    sa_f = subsample(sa, conf.fine_max_samples)
    rate0 = 1.0
    # coarse grid, restricted to offsets for which any track overlaps at all
    lo = max(-conf.search_range_s, min(s.t0 for s in segs_b) - max(s.t1 for s in segs_a))
    hi = min(conf.search_range_s, max(s.t1 for s in segs_b) - min(s.t0 for s in segs_a))
    if hi <= lo:
        return _failed("no overlapping motion: the tracks cannot overlap in time within the search range", base)
    offs = np.arange(np.floor(lo / conf.coarse_step_s), np.ceil(hi / conf.coarse_step_s) + 1) * conf.coarse_step_s
    def need(kk: str) -> float:  # a free trajectory model fits chance pairings too: it needs a clearer peak
        # the plane + parallax epipole is fitted to the trajectories too: wrong P peaks reached 1.46 (branpor)
        return conf.min_peak_ratio if kk == "static" else conf.min_peak_ratio_trajectory

    def good(sv, kk):
        return (sv["peak_ratio"] >= need(kk) and sv["peak_score"] >= conf.min_support
                and not sv.get("hill_width_s", 0.0) > conf.max_hill_s)

    searches = {}
    vet_failed = False
    if F is not None:
        searches["static"] = _search(sa_c, sa_f, segs_b, offs, rate0, conf, F, rng, "F")
        if conf.check_static and good(searches["static"], "static"):
            # vet the static F where it peaks: the trajectories' own models, fitted at the same
            # offsets, must not explain far more (else the static F is wrong and all models run)
            o0 = searches["static"]["offset_s"]
            win = o0 + np.arange(-2, 3) * conf.fine_step_s
            local = {kk: float(score_offsets(sa_f, segs_b, win, rate0, conf.inlier_px, conf, None, rng, kk)[0].max())
                     for kk in conf.models}
            base["static_vet"] = {"offset_s": o0, "static_score": searches["static"]["peak_score"], "trajectory": local}
            vet_failed = searches["static"]["peak_score"] < conf.static_min_share * max(local.values(), default=0.0)
    static_good = F is not None and not vet_failed and good(searches["static"], "static")
    if H_static is not None and conf.parallax and not static_good:
        searches["P"] = _search(subsample(sa, conf.parallax_coarse_samples), sa_f, segs_b, offs, rate0, conf, None, rng,
                                "P", np.asarray(H_static, float))
    if not static_good and not ("P" in searches and good(searches["P"], "P")):
        for kk in model_order(conf):
            searches[kk] = _search(sa_c, sa_f, segs_b, offs, rate0, conf, None, rng, kk)
            if conf.stop_at_good_model and good(searches[kk], kk):
                break
    # the model with the most distinct peak wins (planar motion: H; 3D motion: F); a good static F
    # is preferred unless the trajectories' own model explains far more (then the static F is wrong)
    traj_models = [k for k in searches if k not in ("static", "P")]
    traj_best = max([searches[k]["peak_score"] for k in traj_models if good(searches[k], k)], default=0.0)
    static_ok = "static" in searches and good(searches["static"], "static") and (
        searches["static"]["peak_score"] >= conf.static_min_share * traj_best
    )
    key = max(searches, key=lambda kk: (kk == "static" and static_ok, kk == "P" and good(searches[kk], kk),
                                        good(searches[kk], kk) and kk != "static",
                                        searches[kk]["peak_score"] * min(searches[kk]["peak_ratio"], 3.0)))
    srch = searches[key]
    kind = "F" if key == "static" else key
    static = key == "static"
    base["F_source"] = "static" if static else ("static homography + trajectory epipole" if kind == "P"
                                                else "trajectories")
    base["score_curve"] = {"offset_s": offs, "score": srch["coarse"]}
    base["model"] = kind
    base["searches"] = {kk: {x: v for x, v in sv.items() if x not in ("coarse", "M")} for kk, sv in searches.items()}
    base |= {x: srch[x] for x in ("peak_score", "second_peak_score", "peak_ratio", "coarse_peaks_s")}
    if srch["peak_score"] <= 0:
        return _failed("no overlapping motion: no epipolar-consistent trajectory correspondences at any offset", base)
    best, second, ratio = srch["peak_score"], srch["second_peak_score"], srch["peak_ratio"]
    tried = "; models tried: " + ", ".join(
        f"{kk} peak {sv['offset_s']:.2f} s ratio {sv['peak_ratio']:.2f}"
        + (f" hill {sv['hill_width_s']:.1f} s" if np.isfinite(sv.get("hill_width_s", np.nan)) else "")
        for kk, sv in searches.items())
    if best < conf.min_support:
        return _failed(
            f"too little trajectory support: {best:.0f} distinct inlier cells < {conf.min_support} "
            "(single short track or no common motion)",
            base,
        )
    flat = srch.get("hill_width_s", 0.0) > conf.max_hill_s
    if flat or ratio < need(key):
        motion = _motion_note(searches, sa_f, segs_b, rate0, F, H_static, conf, max(fps_a, fps_b))
        base["epipolar_motion"] = motion[0]
    if flat:
        return _failed(
            f"flat score curve ({kind}): the support stays >= {conf.peak_hill_share:.0%} of the best over "
            f"{srch['hill_width_s']:.1f} s (> {conf.max_hill_s} s): too little motion to fix the offset"
            + motion[1] + tried,
            base,
        )
    ambiguous = None  # the failed record of an ambiguous pair; its best peak is still refined as a candidate
    if ratio < need(key):
        ambiguous = _failed(
            f"ambiguous offset ({kind}{' from the trajectories alone' if key in ('F', 'H') else ''}): best peak "
            f"{best:.0f} at {srch['offset_s']:.2f} s vs {second:.0f} at "
            f"{srch['second_offset_s']:.2f} s (ratio {ratio:.2f} < {need(key)})" + motion[1] + tried,
            base,
        )
        if not conf.candidates:
            return ambiguous
    def refine_best() -> dict:
        """Refine the best peak into the record (the ambiguous pair's candidate)."""
        offset0, M0 = srch["offset_s"], srch["M"]
        if M0 is None:
            return _with_candidate(ambiguous, _failed("no model could be estimated at the best offset", base))
        Hs = np.asarray(H_static, float) if kind == "P" else None
        ref = refine(sa, segs_b, rate0, offset0, np.asarray(M0, float), conf, fix_model=static, kind=kind, H=Hs)
        pairs = track_pairs(sa, segs_b, ref["i"], ref["k"], ref["d"], conf, ref["sigma_px"])
        # further passes restricted to the associated track pairs (no cross-object outliers), until the
        # associated pairs no longer change (the estimate and the association agree)
        rounds = 0
        while pairs and rounds < conf.refine_rounds:
            rounds += 1
            allowed = {(p["track_a"], p["track_b"]) for p in pairs}
            ref = refine(sa, segs_b, ref["rate"], ref["offset"], ref["model"], conf, static, kind, allowed, H=Hs)
            mk, mm = ("F", ref["F"]) if kind == "P" else (kind, ref["model"])
            i_all, k_all, _, d_all = _associate(sa, segs_b, ref["rate"], ref["offset"], mm, mk)
            pairs = track_pairs(sa, segs_b, i_all, k_all, d_all, conf, ref["sigma_px"])
            if {(p["track_a"], p["track_b"]) for p in pairs} == allowed:
                break
        base["association_rounds"] = rounds
        sigma_assoc = ref["sigma_px"]
        # a rate that does not differ significantly from the nominal fps ratio is held at it: its
        # noise (tracking errors) would otherwise tilt the mapping, which is extrapolated from the
        # middle of the overlap to frame 0 and to the ends
        rate_free = dict(rate=ref["rate"], sigma_rate=float(np.sqrt(ref["cov"][0, 0])) if np.isfinite(ref["cov"][0, 0]) else None)
        base["rate_free_fit"] = rate_free
        held = (conf.refine_rate and conf.rate_hold_z > 0 and rate_free["sigma_rate"] is not None
                and abs(ref["rate"] - rate0) < conf.rate_hold_z * rate_free["sigma_rate"])
        if held:
            allowed = {(p["track_a"], p["track_b"]) for p in pairs} or None
            ref_h = refine(sa, segs_b, rate0, ref["offset"] + (ref["rate"] - rate0) * float(np.median(sa.t[ref["i"]])),
                           ref["model"], replace(conf, refine_rate=False), static, kind, allowed, H=Hs)
            if ref_h["n_inliers"] >= conf.min_support:
                cov_h = ref_h["cov"].copy()
                cov_h[0, 0] = rate_free["sigma_rate"] ** 2  # the rate's uncertainty stays that of the free fit
                ref = ref_h | {"cov": cov_h}
            else:
                held = False
        base["rate_held_nominal"] = bool(held)
        rate, offset = ref["rate"], ref["offset"]
        a = rate * fps_b / fps_a
        b = offset * fps_b
        cov = ref["cov"]
        sd_rate, sd_off = (float(np.sqrt(cov[0, 0])), float(np.sqrt(cov[1, 1]))) if np.all(np.isfinite(cov)) else (np.nan, np.nan)
        alpha_b = 1.0 / (a * fps_a)
        dims = 2 if kind == "H" else 1  # transfer (H) or Sampson residuals: the pairs' median bound
        out = base | dict(
            status="ok",
            reason="",
            a=a,
            b=b,
            sigma_a=sd_rate * fps_b / fps_a,
            sigma_b=sd_off * fps_b,
            rate=rate,
            offset_s=offset,
            tau_mid_a=float(np.median(sa.t[ref["i"]])) if len(ref["i"]) else 0.0,
            sigma_rate=sd_rate,
            sigma_offset_s=sd_off,
            alpha_a=1.0 / fps_a,
            beta_a=0.0,
            alpha_b=alpha_b,
            beta_b=-b * alpha_b,
            sigma_beta_b_s=sd_off / rate,
            F=ref["F"] if kind in ("F", "P") else None,
            H=ref["model"] if kind == "H" else None,
            H_static=Hs,
            epipole_b=ref["model"] if kind == "P" else None,
            n_inliers=ref["n_inliers"],
            n_associated_samples=int(len(ref["d"])),
            residual_px=ref["sigma_px"],
            track_pairs=reported_pairs(pairs, conf, sigma_assoc, dims),
            n_track_pairs_refined=len(pairs),
            pair_median_max_px=pair_median_max(conf, sigma_assoc, dims),
        )
        out["time_s"] = time.perf_counter() - t_start
        if ref["n_inliers"] < conf.min_support:
            return _with_candidate(ambiguous, _failed(f"refinement kept only {ref['n_inliers']} inliers", out))
        if abs(rate - 1.0) > conf.max_rate_change:
            return _with_candidate(ambiguous, _failed(
                f"refinement moved the frame-rate ratio by {100 * (rate - 1):+.2f} % from the nominal fps "
                f"(more than {100 * conf.max_rate_change:.1f} %): not trusted" + tried, out))
        if ambiguous is not None:
            return _with_candidate(ambiguous, out | {"status": "unreliable", "reason": ambiguous["reason"]})
        log.info(
            "sync %s__%s: frame_b = %.6f frame_a + %.3f (+-%.3f frames), %d inliers, %d track pairs, %.1f s",
            names[0], names[1], a, b, out["sigma_b"], ref["n_inliers"], len(pairs), out["time_s"],
        )
        return out

    if ambiguous is None:
        return refine_best()
    try:
        return refine_best()
    except (np.linalg.LinAlgError, ValueError, cv2.error) as exc:
        why = f"candidate refinement failed: {type(exc).__name__}: {exc}"
        log.info("sync %s__%s: %s", names[0], names[1], why)
        return _with_candidate(ambiguous, {"status": "failed", "reason": why})


def _motion_note(searches: dict, sa: Samples, segs_b: list[Segment], rate: float, F: Array | None,
                 H_static: Array | None, conf: SyncConf, fps_fast: float) -> tuple[dict, str]:
    """epipolar_motion at the best peak of the most trusted epipolar model searched (static F,
    plane + parallax, trajectory F), and a sentence for a failure reason: how far a one-frame
    offset error moves the associated points off their epipolar lines. ({} , "") when no
    epipolar model was searched."""
    for kk in ("static", "P", "F"):
        sv = searches.get(kk)
        if sv is None or sv.get("M") is None or not np.isfinite(sv.get("offset_s", np.nan)):
            continue
        Fm = F if kk == "static" else (parallax_F(sv["M"], H_static) if kk == "P" else sv["M"])
        if Fm is None:
            continue
        em = epipolar_motion(sa, segs_b, rate, sv["offset_s"], np.asarray(Fm, float), conf) | {"model": kk}
        if not np.isfinite(em["across_px_s"]):
            continue
        px = em["across_rms_px_s"] / fps_fast
        head = "objects move mostly along their epipolar lines" if em["across_share"] < 0.25 else "epipolar motion"
        return em, (f"; {head} ({kk} at {sv['offset_s']:.2f} s, {em['n']} samples): median speed "
                    f"{em['along_px_s']:.1f} px/s along vs {em['across_px_s']:.2f} px/s across, so a one-frame offset "
                    f"error moves points {px:.3f} px (rms) off their lines (inlier threshold {conf.inlier_px} px)")
    return {}, ""


def invert_pair(rec: dict) -> tuple[float, float]:
    """(a', b') of the inverse mapping frame_a = a' frame_b + b' for a pair record."""
    return 1.0 / rec["a"], -rec["b"] / rec["a"]


# ---------------------------------------------------------------- many cameras
def _edge(E: dict, ci: str, cj: str) -> tuple[float, float] | None:
    """(rate, offset) of tau_j = rate tau_i + offset from the pair records E (either direction)."""
    if (ci, cj) in E:
        return E[(ci, cj)]["rate"], E[(ci, cj)]["offset_s"]
    if (cj, ci) in E:
        r = E[(cj, ci)]
        return 1.0 / r["rate"], -r["offset_s"] / r["rate"]
    return None


def check_candidates(fps: dict[str, float], ok: dict[tuple[str, str], dict], cand: dict[tuple[str, str], dict],
                     tol_frames: float = 2.0) -> dict[tuple[str, str], dict]:
    """Cycle-consistency check of candidate edges (the refined best peaks of ambiguous pairs).

    ok / cand: {(camera_a, camera_b): record with rate, offset_s (tau_b = rate tau_a + offset, own
    clocks in s) and tau_mid_a (middle of the pair's overlap on a's clock)}. For a candidate (i, j)
    every third camera k with edges (i, k) and (k, j) in ok or cand closes a triangle: the mapping
    i -> k -> j against i -> j at tau_mid_a, in frames of the triangle's fastest camera. A wrong
    peak closes a triangle only if another edge is wrong by the opposite amount. Accepted: at
    least one triangle closes within tol_frames and no triangle whose two other edges are both
    "ok" misses it. Two cameras: no triangle, nothing accepted.
    Returns {pair: {accepted, reason, peak_ratio, triangles: [{via, residual_frames, closes,
    other_edges_ok}]}}."""
    E = ok | cand
    out = {}
    for (ci, cj), r in cand.items():
        tri = []
        t = float(r.get("tau_mid_a", 0.0))
        direct = r["rate"] * t + r["offset_s"]
        for ck in sorted({c for e in E for c in e} - {ci, cj}):
            e1, e2 = _edge(E, ci, ck), _edge(E, ck, cj)
            if e1 is None or e2 is None:
                continue
            via = e2[0] * (e1[0] * t + e1[1]) + e2[1]
            res = (via - direct) * max(fps[ci], fps[cj], fps[ck])
            others_ok = _edge(ok, ci, ck) is not None and _edge(ok, ck, cj) is not None
            tri.append(dict(via=ck, residual_frames=float(res), closes=bool(abs(res) <= tol_frames),
                            other_edges_ok=bool(others_ok)))
        closes = [x for x in tri if x["closes"]]
        contra = [x for x in tri if not x["closes"] and x["other_edges_ok"]]
        if not tri:
            why = "no triangle with other edges: the candidate cannot be checked"
        elif contra:
            why = ("contradicts the ok pairs via " + ", ".join(f"{x['via']}: {x['residual_frames']:+.2f}" for x in contra)
                   + f" frames (> {tol_frames})")
        elif not closes:
            why = (f"closes no triangle within {tol_frames} frames (via "
                   + ", ".join(f"{x['via']}: {x['residual_frames']:+.2f}" for x in tri) + ")")
        else:
            why = ("closes the triangles via " + ", ".join(f"{x['via']} ({x['residual_frames']:+.3f} frames)"
                                                          for x in closes) + f" within {tol_frames} frames")
        acc = bool(closes) and not contra
        log.info("sync candidate %s__%s (peak ratio %.2f): %s, %s", ci, cj, r.get("peak_ratio", float("nan")),
                 "accepted" if acc else "rejected", why)
        out[(ci, cj)] = dict(accepted=acc, reason=why, peak_ratio=r.get("peak_ratio"), triangles=tri)
    return out


def solve_cameras(
    cameras: list[str],
    fps: dict[str, float],
    pairs: dict[tuple[str, str], dict],
    max_residual_frames: float = 2.0,
    cycle_tol_frames: float = 2.0,
) -> dict:
    """One clock mapping per camera from the pairwise results (reference = cameras[0]).

    Camera clocks tau_i = frame / fps_i; reference time T = A_i tau_i + B_i (A_ref = 1, B_ref = 0).
    A pair (i, j) with tau_j = rate tau_i + offset gives A_i = A_j rate and B_i = A_j offset + B_j.
    log A and then B are solved by weighted linear least squares over the "ok" pairs and the
    candidate edges accepted by cycle consistency (check_candidates: the refined best peak of an
    ambiguous pair, sync_pair's `candidate`, is used only when it closes a triangle with other
    edges within cycle_tol_frames and contradicts no triangle of two "ok" pairs); pairs whose
    residual exceeds max_residual_frames (frames of the faster camera) are dropped one at a time.
    Returns per camera alpha (= A_i / fps_i), beta (= B_i), sigma_beta, status, reason, plus the
    pairs used and rejected, the candidates with their triangles, per-pair residuals and the
    cycle residuals of every triangle.
    """
    idx = {c: n for n, c in enumerate(cameras)}
    ok = {k: v for k, v in pairs.items() if v.get("status") == "ok" and k[0] in idx and k[1] in idx}
    cand = {k: v["candidate"] for k, v in pairs.items()
            if v.get("status") != "ok" and k[0] in idx and k[1] in idx
            and (v.get("candidate") or {}).get("status") == "unreliable"}
    checks = check_candidates(fps, ok, cand, cycle_tol_frames)
    accepted = {k: cand[k] for k, c in checks.items() if c["accepted"]}
    ok = ok | accepted
    used = dict(ok)
    rejected: dict[str, str] = {}

    def solve(use):
        n = len(cameras)
        rows_a, rhs_a, w_a, rows_b = [], [], [], []
        for (ci, cj), r in use.items():
            i, j = idx[ci], idx[cj]
            row = np.zeros(n)
            row[i], row[j] = 1.0, -1.0
            rows_a.append(row)
            rhs_a.append(np.log(r["rate"]))
            sr = r.get("sigma_rate") or 1e-4
            w_a.append(1.0 / max(sr, 1e-7))
            rows_b.append((i, j, r))
        # reference gauge
        g = np.zeros(n)
        g[0] = 1.0
        Aa = np.vstack(rows_a + [g]) if rows_a else g[None]
        wa = np.r_[w_a, 1e6] if rows_a else np.array([1e6])
        la = np.linalg.lstsq(Aa * wa[:, None], np.r_[rhs_a, 0.0] * wa, rcond=None)[0]
        A = np.exp(la)
        Ab, rb, wb = [], [], []
        for i, j, r in rows_b:
            row = np.zeros(n)
            row[i], row[j] = 1.0, -1.0  # B_i - B_j = A_j offset
            Ab.append(row)
            rb.append(A[j] * r["offset_s"])
            so = r.get("sigma_offset_s") or 1e-3
            wb.append(1.0 / max(so * A[j], 1e-6))
        Bm = np.vstack(Ab + [g]) if Ab else g[None]
        wbb = np.r_[wb, 1e6] if Ab else np.array([1e6])
        sol = np.linalg.lstsq(Bm * wbb[:, None], np.r_[rb, 0.0] * wbb, rcond=None)
        B = sol[0]
        return A, B

    def connected(use):
        seen, stack = {cameras[0]}, [cameras[0]]
        while stack:
            c = stack.pop()
            for a, b in use:
                for x, y in ((a, b), (b, a)):
                    if x == c and y not in seen:
                        seen.add(y)
                        stack.append(y)
        return seen

    def pair_residuals(A, B, use):
        out = {}
        for (ci, cj), r in use.items():
            i, j = idx[ci], idx[cj]
            # predicted tau_j at the middle of the overlap of tau_i: from T = A_i tau_i + B_i = A_j tau_j + B_j
            tau_i = r.get("tau_mid_a", 0.0)
            pred = (A[i] * tau_i + B[i] - B[j]) / A[j]
            meas = r["rate"] * tau_i + r["offset_s"]
            fmax = max(fps[ci], fps[cj])
            out[(ci, cj)] = dict(
                offset_residual_s=float(pred - meas),
                offset_residual_frames=float((pred - meas) * fmax),
                rate_residual=float(A[i] / A[j] - r["rate"]),
            )
        return out

    while True:
        A, B = solve(used)
        res = pair_residuals(A, B, used)
        worst = max(res, key=lambda k: abs(res[k]["offset_residual_frames"]), default=None)
        if worst is None or abs(res[worst]["offset_residual_frames"]) <= max_residual_frames:
            break
        trial = {k: v for k, v in used.items() if k != worst}
        if connected(trial) != connected(used):
            break  # cannot drop the only link of a camera
        rejected["__".join(worst)] = f"residual {res[worst]['offset_residual_frames']:.2f} frames in the joint solve"
        used = trial
    reach = connected(used)
    per_cam = {}
    for c in cameras:
        i = idx[c]
        if c in reach:
            per_cam[c] = dict(alpha=A[i] / fps[c], beta=B[i], fps=fps[c], status="ok", reason="")
        else:
            per_cam[c] = dict(alpha=None, beta=None, fps=fps[c], status="failed",
                              reason=f"no successful sync chain to the reference camera {cameras[0]}")
    # cycle residuals over triangles of successful pairs (i -> j -> k vs i -> k), at tau_i = 0
    cycles = []
    for n1 in range(len(cameras)):
        for n2 in range(n1 + 1, len(cameras)):
            for n3 in range(n2 + 1, len(cameras)):
                ci, cj, ck = cameras[n1], cameras[n2], cameras[n3]
                # over all successful pairs (accepted candidates too), rejected ones included
                m_ij, m_jk, m_ik = _edge(ok, ci, cj), _edge(ok, cj, ck), _edge(ok, ci, ck)
                if None in (m_ij, m_jk, m_ik):
                    continue
                rate = m_jk[0] * m_ij[0]
                off = m_jk[0] * m_ij[1] + m_jk[1]
                cycles.append(dict(
                    cameras=[ci, cj, ck],
                    offset_residual_s=float(off - m_ik[1]),
                    offset_residual_frames=float((off - m_ik[1]) * fps[ck]),
                    rate_residual=float(rate - m_ik[0]),
                ))
    direct = connected({k: v for k, v in used.items() if k not in accepted}) if accepted else reach
    for c in cameras:
        if per_cam[c]["status"] == "ok" and c != cameras[0] and c not in direct:
            per_cam[c]["reason"] = "synchronised through candidate edges accepted by cycle consistency"
    return dict(
        reference=cameras[0],
        cameras=per_cam,
        pairs_used=sorted("__".join(k) for k in used),
        pairs_rejected=rejected,
        pairs_failed={"__".join(k): v.get("reason", "") for k, v in pairs.items() if v.get("status") != "ok"},
        pairs_accepted_by_cycles=sorted("__".join(k) for k in accepted if k in used),
        candidates={"__".join(k): v for k, v in checks.items()},
        cycle_tol_frames=cycle_tol_frames,
        pair_residuals={"__".join(k): v for k, v in pair_residuals(A, B, used).items()},
        cycle_residuals=cycles,
        status="ok" if all(v["status"] == "ok" for v in per_cam.values()) else ("failed" if len(reach) == 1 else "unreliable"),
        convention="frame j of camera i is at t = alpha_i * j + beta_i seconds on the reference clock",
    )


# ---------------------------------------------------------------- plots and file-level entries
def plot_pair(rec: dict, tracks_a: pd.DataFrame, tracks_b: pd.DataFrame, path) -> None:
    """PNG: score against offset (the peak should be obvious) and associated tracks after sync.

    Middle: associated tracks in a's image (with b's tracks transferred by H when the model is
    H). Bottom: residual of the raw track points after sync (b's frames mapped to a's clock, a's
    track interpolated there) against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(3, 1, figsize=(10, 11), constrained_layout=True, height_ratios=[1, 1.6, 1])
    sc = rec.get("score_curve") or {}
    o, s = np.asarray(sc.get("offset_s", []), float), np.asarray(sc.get("score", []), float)
    ax = axs[0]
    if len(o):
        ax.plot(o, s, lw=0.8, color="k")
    if rec.get("status") == "ok":
        ax.axvline(rec["offset_s"], color="r", lw=0.8, ls="--", label=f"offset {rec['offset_s']:.3f} s")
        ax.legend(loc="upper right")
    ax.set_xlabel(f"offset (s): tau_{rec.get('camera_b')} = rate * tau_{rec.get('camera_a')} + offset")
    ax.set_ylabel(f"support ({rec.get('model', 'F')})")
    title = f"{rec.get('camera_a')}__{rec.get('camera_b')}: {rec.get('status')}"
    if rec.get("status") == "ok":
        title += f"  frame_b = {rec['a']:.6f} frame_a + {rec['b']:.3f} (±{rec.get('sigma_b', float('nan')):.3f})"
    else:
        title += f"  ({rec.get('reason', '')[:90]})"
    ax.set_title(title, fontsize=9)
    if rec.get("status") == "ok" and rec.get("track_pairs"):
        cmap = plt.get_cmap("tab10")
        H = np.asarray(rec["H"], float) if rec.get("H") is not None else None
        F = np.asarray(rec["F"], float) if rec.get("F") is not None else None
        for n, p in enumerate(rec["track_pairs"][:10]):
            ga = tracks_a[tracks_a.track_id == p["track_a"]].sort_values("frame")
            gb = tracks_b[tracks_b.track_id == p["track_b"]].sort_values("frame")
            fa_of_b = (gb.frame.to_numpy(float) - rec["b"]) / rec["a"]  # b's frames on a's frame axis
            m = (fa_of_b >= ga.frame.min()) & (fa_of_b <= ga.frame.max())
            if m.sum() < 2:
                continue
            xa = np.column_stack([np.interp(fa_of_b[m], ga.frame, ga[c]) for c in ("x", "y")])
            xb = gb[["x", "y"]].to_numpy(float)[m]
            col = cmap(n % 10)
            axs[1].plot(ga.x, ga.y, "-", color=col, lw=1.5)
            if H is not None:  # b's track transferred into a's image: must lie on a's track
                xt = apply_homography(np.linalg.inv(H), gb[["x", "y"]].to_numpy(float))
                axs[1].plot(xt[:, 0], xt[:, 1], ":", color="k", lw=1.0)
            # residual after sync: a's track interpolated at b's mapped times (raw, unsmoothed points)
            d = model_distance("H", H, xa, xb) if H is not None else np.abs(sampson_signed(F, xa, xb))
            axs[2].plot(fa_of_b[m] / rec["fps_a"], d, ".", ms=2, color=col)
        axs[1].invert_yaxis()
        axs[1].set_aspect("equal", adjustable="datalim")
        axs[1].set_title(
            f"associated tracks in {rec.get('camera_a')} (colour)"
            + (f"; {rec.get('camera_b')} transferred by H (black dotted)" if H is not None else ""),
            fontsize=9,
        )
        axs[2].set_ylim(0, 3 * rec["conf"]["inlier_px"])
        axs[2].set_ylabel("residual after sync (px)")
        axs[2].set_xlabel(f"time on {rec.get('camera_a')}'s clock (s)")
        axs[2].set_title("epipolar (Sampson) or transfer residual of the raw track points", fontsize=9)
    else:
        for ax in axs[1:]:
            ax.text(0.5, 0.5, "no associated tracks", ha="center", va="center", transform=ax.transAxes)
    fig.savefig(path, dpi=80)
    plt.close(fig)


def _intrinsics_from_calib(path, camera_json: dict):
    """Intrinsics of a calib_single.json (status ok) via webcam3d.verification, else None."""
    from webcam3d import io
    from webcam3d.verification import intrinsics_from_calib

    if not path:
        return None
    return intrinsics_from_calib(io.read_json(path), (int(camera_json["width"]), int(camera_json["height"])))


def two_view_undistortion(rec: dict | None, sizes: tuple[tuple[int, int], tuple[int, int]]):
    """Undistortion of both cameras and the static F from a calib_two_view.json record.

    Two-view calibration estimates F jointly with one division parameter per camera; its F acts
    on x = c + (p - c) / (1 + k_pix |p - c|^2) (webcam3d.calib.two_view), which does not depend
    on the focal. The focal is often unreliable or impossible (status "unreliable" or "failed",
    "F and distortions kept") while k_pix is good, so the record is used whenever F and both
    k_pix are finite and F has at least the calibration's min_inliers, whatever its status and
    focal: each camera
    becomes Intrinsics(f = a focal guess, cx, cy, k = k_pix f^2), whose undistort_pixels is exactly
    that map for any f (the guess is the record's focal when finite, else the scale
    max(width, height) / 2). sizes: ((width_a, height_a), (width_b, height_b)).
    When one homography explains more than the calibration's max_homography_fraction of the
    static matches, F is ill-conditioned for points off that plane (the trajectories): F is
    then None and only the undistortion is returned.
    Returns (Intrinsics a, Intrinsics b, F [3 x 3] or None, note) or (None, None, None, reason)."""
    from webcam3d.camera import Intrinsics

    if not rec:
        return None, None, None, "no two-view calibration given"
    min_inl = int((rec.get("conf") or {}).get("min_inliers", 30))
    if rec.get("F") is None or int(rec.get("n_inliers") or 0) < min_inl:
        return None, None, None, (f"two-view calibration status {rec.get('status')} ({rec.get('reason', '')}): "
                                  f"no F with >= {min_inl} inliers")
    try:
        F = np.asarray(rec["F"], float).reshape(3, 3)
        out = []
        for side, (w, h) in zip("ab", sizes):
            kp, cx, cy = (float(rec[f"{x}_{side}"]) for x in ("k_pix", "cx", "cy"))
            f = rec.get(f"f_{side}")
            f = float(f) if f is not None and np.isfinite(float(f)) and float(f) > 0 else max(w, h) / 2.0
            if not np.isfinite([kp, cx, cy]).all():
                raise ValueError(f"k_pix_{side} = {kp}")
            out.append(Intrinsics(int(w), int(h), f, cx, cy, kp * f * f))
    except (KeyError, TypeError, ValueError) as e:
        return None, None, None, f"two-view calibration unusable: {e}"
    if not np.all(np.isfinite(F)):
        return None, None, None, "two-view calibration F is not finite"
    note = (f"two-view calibration ({rec.get('status')}): k_pix_a {out[0].k / out[0].f ** 2:.3g}, "
            f"k_pix_b {out[1].k / out[1].f ** 2:.3g} /px^2, {rec.get('n_inliers')} inliers")
    hf, hmax = rec.get("homography_fraction"), (rec.get("conf") or {}).get("max_homography_fraction", 0.85)
    if hf is not None and np.isfinite(float(hf)) and float(hf) > float(hmax):
        # a (nearly) planar or distant static scene: F is ill-conditioned off that plane and
        # would confidently pick a wrong offset; keep only the distortions
        return out[0], out[1], None, note + (f"; its F not used: one homography explains {float(hf):.0%} of the "
                                              f"static matches (> {float(hmax):.0%}), F ill-conditioned")
    return out[0], out[1], F, note + "; its F as the static F"


def static_homography(xa: Array, xb: Array, conf: SyncConf = SyncConf()) -> tuple[Array | None, int, str]:
    """Homography x_b ~ H x_a of the static matches xa, xb [N x 2] (same pixels as the tracks) by
    MAGSAC++ (static_H_px, seeded); (H, n_inliers, note), H None below static_H_min_inliers.
    The plane it belongs to need not hold the trajectories: F = [e_b]_x H holds for any point."""
    if len(xa) < max(conf.static_H_min_inliers, 4):
        return None, 0, f"{len(xa)} static matches < {conf.static_H_min_inliers}"
    from webcam3d.verification import homography_support

    H, inl = homography_support(np.asarray(xa, np.float64), np.asarray(xb, np.float64), conf.static_H_px, conf.seed,
                                max_iters=5000, confidence=0.999)
    if H is None or not np.all(np.isfinite(H)):
        return None, 0, "no homography fits the static matches"
    n = int(inl.sum())
    note = f"static homography: {n}/{len(xa)} matches within {conf.static_H_px} px"
    if n < conf.static_H_min_inliers:
        return None, n, note + f" (< {conf.static_H_min_inliers}: not used)"
    return H, n, note


def main_pair(conf: dict | SyncConf, tracks_a, tracks_b, camera_a, camera_b, verified, out_json, out_png,
              names: tuple[str, str], calib_a=None, calib_b=None, use_calibration: bool = True,
              calib_two_view=None, use_two_view: bool = True, verified_matches=None) -> dict:
    """File-level entry of one pair: TRACKS tables, camera.json (fps, width, height), optional
    verified-match JSON (F, status "ok" = reliable, frame "distorted"/"undistorted"), optional
    calib_single.json per camera and optional calib_two_view.json -> sync.json and sync.png.

    Pixels and static F, in order of preference:
    1. both calib_single ok (use_calibration): tracks undistorted with them, with the verified F
       when it is in "undistorted" pixels (the verification stage used the same calibrations);
       a verified F in "distorted" pixels is used with the raw tracks;
    2. else, with use_two_view and a usable two-view record (two_view_undistortion): tracks
       undistorted with its k_a / k_b, its F as the static F (the verified F in distorted pixels
       does not fit distorted trajectories when |k| is large);
    3. else raw distorted pixels, with the verified F when it is in "distorted" pixels.
    Whatever the static F, the trajectory models vet it (SyncConf.check_static).
    verified_matches: the verified matches table (xa, ya, xb, yb in distorted px; default: the
    verified JSON's sibling .parquet). With undistorted tracks, a homography fitted to these
    matches (static_homography) gives the plane + parallax model (sync_pair's H_static)."""
    from webcam3d import io, schemas
    from webcam3d.verification import usable_F

    conf = conf if isinstance(conf, SyncConf) else SyncConf.from_dict(conf)
    ta = io.read_table(tracks_a, schemas.TRACKS)
    tb = io.read_table(tracks_b, schemas.TRACKS)
    ja, jb = io.read_json(camera_a), io.read_json(camera_b)
    fa, fb = float(ja["fps"]), float(jb["fps"])
    ia = _intrinsics_from_calib(calib_a, ja) if use_calibration else None
    ib = _intrinsics_from_calib(calib_b, jb) if use_calibration else None
    have_calib = ia is not None and ib is not None
    F, undistort, source = None, have_calib, "calib_single" if have_calib else "none"
    note = "no static F given"
    two_note = ""
    v = io.read_json(verified) if verified else None
    if not have_calib and use_two_view and calib_two_view:
        sizes = ((int(ja["width"]), int(ja["height"])), (int(jb["width"]), int(jb["height"])))
        ta2, tb2, F2, two_note = two_view_undistortion(io.read_json(calib_two_view), sizes)
        if ta2 is not None:
            ia, ib, F, undistort, source = ta2, tb2, F2, True, "calib_two_view"
            note = f"undistorted with {calib_two_view}: {two_note}"
    if source != "calib_two_view" and v is not None:
        frame = v.get("frame", "distorted")
        # any F of reliable matches, whatever its f_status: sync vets a static F itself (check_static)
        Fv = usable_F(v, allow=("ok", "degenerate", "unstable", "none"))
        if Fv is None:
            note = f"static F of {verified} not used: status {v.get('status')} ({v.get('reason', '')})"
        elif frame == "undistorted" and not have_calib:
            note = f"static F of {verified} not used: it is in undistorted pixels and no calibration is available"
        else:
            F = Fv
            undistort = frame == "undistorted"
            source = "calib_single" if undistort else "none"
            note = f"static F from {verified} ({frame} pixels)"
        if two_note:
            note += f"; two-view calibration not used: {two_note}"
    H, h_note = None, "no verified matches"
    if verified_matches is None and verified:
        cand = Path(verified).with_suffix(".parquet")
        verified_matches = cand if cand.is_file() else None
    if verified_matches is not None and conf.parallax:
        if not undistort:
            h_note = "static homography not used: tracks in distorted pixels (no calibration)"
        else:
            m = pd.read_parquet(verified_matches)
            H, _, h_note = static_homography(ia.undistort_pixels(m[["xa", "ya"]].to_numpy(float)),
                                             ib.undistort_pixels(m[["xb", "yb"]].to_numpy(float)), conf)
    if undistort:
        ta = ta.assign(**dict(zip("xy", ia.undistort_pixels(ta[["x", "y"]].to_numpy(float)).T)))
        tb = tb.assign(**dict(zip("xy", ib.undistort_pixels(tb[["x", "y"]].to_numpy(float)).T)))
    log.info("sync %s__%s: %d + %d track rows, fps %.3f / %.3f, %s, %s, %s pixels", *names, len(ta), len(tb), fa, fb,
             note, h_note, "undistorted" if undistort else "distorted")
    rec = sync_pair(ta, tb, fa, fb, conf, F=F, names=names, H_static=H)
    rec |= {"static_F_note": note, "static_H_note": h_note, "pixels": "undistorted" if undistort else "distorted",
            "undistortion_source": source}
    io.write_json(rec, out_json)
    plot_pair(rec, ta, tb, out_png)
    return rec


def main_dataset(pair_jsons: list, camera_jsons: dict, cameras: list[str], out_json,
                 max_residual_frames: float = 2.0, cycle_tol_frames: float = 2.0) -> dict:
    """File-level entry of a dataset: pair sync.json files -> one mapping per camera (solve_cameras;
    candidate edges of ambiguous pairs count only when they close cycles within cycle_tol_frames)."""
    from webcam3d import io

    fps = {c: float(io.read_json(camera_jsons[c])["fps"]) for c in cameras}
    pairs = {}
    for p in pair_jsons:
        r = io.read_json(p)
        pairs[(r["camera_a"], r["camera_b"])] = r
    out = solve_cameras(cameras, fps, pairs, max_residual_frames, cycle_tol_frames)
    if out["pairs_accepted_by_cycles"]:
        log.info("sync: candidate edges accepted by cycle consistency: %s", ", ".join(out["pairs_accepted_by_cycles"]))
    io.write_json(out, out_json)
    return out
