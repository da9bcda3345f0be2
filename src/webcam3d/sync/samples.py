"""Track segments and their samples: smoothing splines per gap-free piece of a 2D track, samples
of camera a's segments at fixed times, and the tentative correspondences (sample of a, segment of
b) of a clock mapping, per offset or over an even grid of offsets."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
import pandas as pd
from scipy.interpolate import make_smoothing_spline

from webcam3d.sync.conf import SyncConf

Array = np.ndarray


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
    yields (j, i [N], k [N], xb [N x 2]). Small chunks keep the temporaries small."""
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
