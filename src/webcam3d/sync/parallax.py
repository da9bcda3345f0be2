"""The plane + parallax model: with the homography H of a planar or distant static scene known,
every fundamental matrix is F = [e_b]_x H and only the 2-dof epipole e_b is free. Support
scores per offset with epipoles proposed by candidate track pairs (score_offsets_parallax)."""

from __future__ import annotations

import numpy as np

from webcam3d.geometry import skew
from webcam3d.sync.conf import SyncConf
from webcam3d.sync.samples import Samples, Segment, _grid_correspondences, _stack_grid

Array = np.ndarray
CHUNK = 1 << 16  # rows per chunk of the epipole columns (cache-sized: the temporaries dominate otherwise)


def parallax_F(e: Array, H: Array) -> Array:
    """Fundamental matrix [e_b]_x H of a static homography H (x_b ~ H x_a on its plane) and the
    epipole e_b [3] (homogeneous px of b): x_b^T F x_a = 0 for every point, on the plane or off it."""
    F = skew(np.asarray(e, float)) @ np.asarray(H, float)
    return F / np.linalg.norm(F)


def _epipole_columns(y0: Array, y1: Array, y2: Array, u: Array, v: Array, H: Array) -> tuple[Array, ...]:
    """_epipole_terms as nine 1-D arrays [N] (L0, L1, L2, Q0 ... Q5): contiguous columns are faster to
    build and to combine than the columns of stacked [N x 3] / [N x 6] arrays."""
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


def score_offsets_parallax(sa: Samples, segs_b: list[Segment], offsets: Array, rate: float, thr: float,
                           conf: SyncConf, H: Array, n_hyp: int | None = None) -> tuple[Array, list]:
    """Support score per offset (s) under the plane + parallax model F = [e_b]_x H (static
    homography H known, only the 2-dof epipole e_b free), vectorised over the offsets.

    Every (segment a, segment b, offset) candidate pair with >= 2 score_pair_min samples proposes
    the epipole that fits its own samples best (least squares on the lines x_b x H x_a, which all
    pass through e_b); the n_hyp (default conf.parallax_hyp) pairs per offset with the most own
    inliers are scored on all correspondences of their offset with the "pairs" support (cells of
    consistent pairs). A chance pairing of two different objects does not have concurrent lines,
    so it neither proposes a consistent epipole nor agrees with one, unlike a free 7-dof F fitted
    to chance points.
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
    y = tuple(np.ascontiguousarray(ya_all[:, q])[i] for q in range(3))
    cols = _chunked_epipole_columns(y, xb, H)
    big = tot >= 2 * conf.score_pair_min
    e_px = _pair_epipoles(y, xb, inv, len(uk), big)
    pj = uk // (na * nb)  # offset index of each candidate pair
    E, n_hyp_off = _epipole_hypotheses(e_px, cols, inv, tot, big, pj, n, thr, conf,
                                       conf.parallax_hyp if n_hyp is None else n_hyp)
    if E is None:
        return np.zeros(n), [None] * n
    return _score_hypotheses(sa, i, j, inv, cols, E, n_hyp_off, tot, pj, thr, conf)


def _chunked_epipole_columns(y: tuple[Array, Array, Array], xb: Array, H: Array) -> tuple[Array, ...]:
    """_epipole_columns of the rows y = H x_a (three columns [N]) and xb [N x 2], built CHUNK rows
    at a time."""
    y0, y1, y2 = y
    u, v = np.ascontiguousarray(xb[:, 0]), np.ascontiguousarray(xb[:, 1])
    cols = tuple(np.empty(len(u)) for _ in range(9))
    for q0 in range(0, len(u), CHUNK):
        q = slice(q0, q0 + CHUNK)
        for dst, src in zip(cols, _epipole_columns(y0[q], y1[q], y2[q], u[q], v[q], H)):
            dst[q] = src
    return cols


def _pair_epipoles(y: tuple[Array, Array, Array], xb: Array, inv: Array, n_pairs: int, big: Array) -> Array:
    """Least-squares epipole [n_pairs x 3] (unit homogeneous px of b) of each candidate pair (rows
    grouped by inv) from its lines x_b x H x_a, in normalised coordinates; NaN unless big."""
    y0, y1, y2 = y
    u, v = np.ascontiguousarray(xb[:, 0]), np.ascontiguousarray(xb[:, 1])
    c = xb.mean(0)
    s = 1.0 / max(float(np.std(xb - c)), 1.0)
    un, vn = (u - c[0]) * s, (v - c[1]) * s
    with np.errstate(invalid="ignore", divide="ignore"):
        yn0, yn1 = (y0 / y2 - c[0]) * s, (y1 / y2 - c[1]) * s
    # (un, vn, 1) x (yn0, yn1, 1), non-finite -> 0
    ln = [np.where(np.isfinite(z), z, 0.0) for z in (vn - yn1, yn0 - un, un * yn1 - vn * yn0)]
    del un, vn, yn0, yn1
    S = np.zeros((n_pairs, 3, 3))
    for a_ in range(3):
        for b_ in range(a_, 3):
            S[:, a_, b_] = S[:, b_, a_] = np.bincount(inv, weights=ln[a_] * ln[b_], minlength=n_pairs)
    del ln
    e_n = np.full((n_pairs, 3), np.nan)
    if big.any():
        e_n[big] = np.linalg.eigh(S[big])[1][:, :, 0]
    Tinv = np.array([[1 / s, 0, c[0]], [0, 1 / s, c[1]], [0, 0, 1.0]])
    e_px = e_n @ Tinv.T  # normalised -> homogeneous px of b
    e_px /= np.linalg.norm(e_px, axis=1, keepdims=True)
    return e_px


def _epipole_hypotheses(e_px: Array, cols: tuple[Array, ...], inv: Array, tot: Array, big: Array, pj: Array,
                        n: int, thr: float, conf: SyncConf, n_hyp: int) -> tuple[Array | None, Array | None]:
    """The epipoles of the n_hyp candidate pairs per offset with the most own inliers (under their
    own epipole), best first: (E [n x M x 3], NaN where an offset has fewer; hypotheses per offset
    [n]), or (None, None) when no pair proposes one."""
    n_pairs = len(tot)
    num, den = _sampson_epipole_columns(*(np.ascontiguousarray(e_px[:, q])[inv] for q in range(3)), cols)
    with np.errstate(invalid="ignore", divide="ignore"):
        d_own = np.abs(num) / np.sqrt(den)
    n_own = np.bincount(inv, weights=(d_own < thr).astype(float), minlength=n_pairs)
    del num, den, d_own
    cand = big & (n_own >= conf.score_pair_ratio * tot) & (n_own >= 2 * conf.score_pair_min)
    ci = np.flatnonzero(cand)
    ci = ci[np.lexsort((-n_own[ci], pj[ci]))]
    rank = np.arange(len(ci)) - np.searchsorted(pj[ci], pj[ci])
    ci = ci[rank < n_hyp]
    rank = rank[rank < n_hyp]
    M = int(rank.max()) + 1 if len(rank) else 0
    if M == 0:
        return None, None
    E = np.full((n, M, 3), np.nan)
    E[pj[ci], rank] = e_px[ci]
    return E, np.bincount(pj[ci], minlength=n)


def _score_hypotheses(sa: Samples, i: Array, j: Array, inv: Array, cols: tuple[Array, ...], E: Array,
                      n_hyp_off: Array, tot: Array, pj: Array, thr: float, conf: SyncConf) -> tuple[Array, list]:
    """"pairs" support of every epipole hypothesis E [n x M x 3] on all rows of its offset; per
    offset the best score and its epipole (None when no hypothesis scores)."""
    n, M, n_pairs = len(E), E.shape[1], len(tot)
    # rows ordered by their offset's number of hypotheses (descending): hypothesis m applies to a
    # prefix of the rows (no masked copies); (pair, cell) ids once, so that each hypothesis counts
    # distinct cells per pair without a sort
    order = np.argsort(-n_hyp_off[j], kind="stable")
    j, inv = j[order], inv[order]
    cols = tuple(z[order] for z in cols)
    n_rows = np.searchsorted(-n_hyp_off[j], -np.arange(M), side="left")  # rows whose offset has > m hypotheses
    pc_pair, pc_id = _pair_cells(inv, np.floor(sa.xy[i[order]] / conf.cell_px).astype(np.int64))
    del order
    scores = np.zeros(n)
    best = np.full(n, -1)
    thr2 = float(thr) ** 2
    for m in range(M):
        q = slice(0, int(n_rows[m]))
        Er = E[:, m][j[q]]
        num, den = _sampson_epipole_columns(Er[:, 0], Er[:, 1], Er[:, 2], tuple(z[q] for z in cols))
        ok = num * num < thr2 * den  # |Sampson| < thr (den = 0 or NaN: not an inlier)
        n_in = np.bincount(inv[q][ok], minlength=n_pairs)
        good = (n_in >= conf.score_pair_min) & (n_in >= conf.score_pair_ratio * tot)
        mm = np.flatnonzero(ok)
        mm = mm[good[inv[mm]]]
        if len(mm) == 0:
            continue
        hit = np.zeros(len(pc_pair), bool)
        hit[pc_id[mm]] = True
        per_pair = np.bincount(pc_pair[hit], minlength=n_pairs)
        sc = np.bincount(pj, weights=per_pair, minlength=n)
        better = sc > scores
        scores[better], best[better] = sc[better], m
    eps = [E[q, best[q]] if best[q] >= 0 else None for q in range(n)]
    return scores, eps


def _pair_cells(inv: Array, cells: Array) -> tuple[Array, Array]:
    """Distinct (candidate pair, integer cell [N x 2]) keys of the rows: (candidate pair of each
    key, key id of each row [N])."""
    c0_, c1_ = cells[:, 0] - cells[:, 0].min(), cells[:, 1] - cells[:, 1].min()
    ncell = (int(c0_.max()) + 1) * (int(c1_.max()) + 1)
    pc_key, pc_id = np.unique(inv.astype(np.int64) * ncell + c0_ * (int(c1_.max()) + 1) + c1_, return_inverse=True)
    return pc_key // ncell, pc_id
