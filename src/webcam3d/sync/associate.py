"""Association of the two cameras' tracks at a clock mapping: the best segment of b per sample
of a (_associate), the track pairs those associations support (track_pairs) and the pairs that
are reported (reported_pairs)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from webcam3d.sync.conf import SyncConf
from webcam3d.sync.samples import Samples, Segment, correspondences
from webcam3d.sync.scoring import model_distance

Array = np.ndarray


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
    1-D bound of Sampson residuals is applied to the reported pairs, reported_pairs), and,
    greedily by inlier count, neither of its tracks is already paired with another track over an
    overlapping time interval (one object per track at any time; sequential fragments of one
    object are allowed).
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
    threshold with a median residual larger than Gaussian noise gives."""
    med_max = pair_median_max(conf, sigma_px, residual_dims)
    return [p for p in pairs if p["median_px"] <= med_max]
