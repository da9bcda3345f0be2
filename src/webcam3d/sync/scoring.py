"""Support scores of a clock offset: how many distinct image cells the epipolar-consistent
(or, for planar motion, homography-consistent) correspondences cover, for a static F
(vectorised over a grid of offsets) or a model fitted by MAGSAC++ per offset."""

from __future__ import annotations

import cv2
import numpy as np

from webcam3d.geometry import homographies_dlt, homography_dlt, sampson_distance, transfer_error
from webcam3d.sync.conf import SyncConf
from webcam3d.sync.samples import Samples, Segment, _correspondences_per_offset, _grid_correspondences

Array = np.ndarray


def _support(xa: Array, xb: Array, cell: float) -> int:
    """Distinct occupied cells, the smaller of the two views (degeneracy-proof inlier count)."""
    if len(xa) == 0:
        return 0
    ca = np.unique(np.floor(xa / cell).astype(np.int64), axis=0)
    cb = np.unique(np.floor(xb / cell).astype(np.int64), axis=0)
    return int(min(len(ca), len(cb)))


def _distinct_cells(group: Array, cells: Array, n_groups: int) -> Array:
    """Number of distinct integer cells [N x 2] per group id [N] (< n_groups), [n_groups]: one
    1-D unique of a combined int64 key (faster than the unique rows of a stacked array)."""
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
        return sampson_distance(M, xa, xb)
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


def score_offsets(sa: Samples, segs_b: list[Segment], offsets: Array, rate: float, thr: float, conf: SyncConf,
                  F: Array | None = None, rng: np.random.Generator | None = None, kind: str = "F",
                  coarse: bool = False) -> tuple[Array, list]:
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
            ok = sampson_distance(F, sa.xy[i], xb) < thr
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
