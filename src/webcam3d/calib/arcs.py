"""Line arcs of a grey image for the single-view calibration. Under the division model a
straight scene line images to a circle; its image is found as a chain of OpenCV LSD line
segments (each a short chord of the circle) whose points, moved to the gradient peak across the
segment, keep fitting one circle as the chain grows end to end."""

from __future__ import annotations

import cv2
import numpy as np
from scipy.spatial import cKDTree

from webcam3d.calib.options import SingleViewConf

Array = np.ndarray


def detect_arcs(gray: Array, conf: SingleViewConf = SingleViewConf()) -> list[Array]:
    """Circular arcs of a grey image [H x W] uint8: a list of [M_i x 2] arrays of sub-pixel edge
    points (COLMAP convention, pixel centres at +0.5), each a clean circle (rms within
    conf.max_arc_rms_px) at least conf.min_arc_px points long (scaled with image size / 1000)."""
    if gray.ndim != 2:
        raise ValueError(f"detect_arcs: expected a grey image [H x W], got shape {gray.shape}")
    size = max(gray.shape) / 1000.0
    segs = line_segments(gray, max(5.0, conf.segment_min_px * max(size, 0.5)))
    if len(segs) == 0:
        return []
    pts = segment_points(gray, segs, conf.blur_sigma, conf.trim_px)
    min_px = max(15, int(conf.min_arc_px * max(size, 0.5)))
    out = []
    for p in _chain(pts, _links(segs, conf.link_gap_frac * max(gray.shape), conf.link_turn_deg), conf.max_arc_rms_px):
        if len(p) < min_px:
            continue
        rms, extent = _circle_rms(p)
        if rms <= conf.max_arc_rms_px and extent >= 0.8 * min_px:
            out.append(p)
    return out


def line_segments(gray: Array, min_len: float) -> Array:
    """LSD line segments [N x 4] (x0, y0, x1, y1; OpenCV pixel convention, centres at integers)
    at least min_len pixels long."""
    segs = cv2.createLineSegmentDetector(cv2.LSD_REFINE_STD).detect(gray)[0]
    if segs is None:
        return np.zeros((0, 4))
    segs = segs.reshape(-1, 4).astype(float)
    return segs[np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1]) >= min_len]


def segment_points(gray: Array, segs: Array, blur_sigma: float, trim: float, reach: float = 2.0) -> list[Array]:
    """Points every pixel along each segment but the trim px at both ends (junctions and
    corners bend the edge there), moved across it to the parabolic peak of the gradient magnitude
    within +-reach px (the edge itself, which curves where the chord does not).
    Returns one [M_i x 2] array per segment (COLMAP convention)."""
    g = gray.astype(np.float32)
    if blur_sigma > 0:
        g = cv2.GaussianBlur(g, (0, 0), blur_sigma)
    mag = np.hypot(cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3), cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)).astype(np.float32)
    length = np.hypot(segs[:, 2] - segs[:, 0], segs[:, 3] - segs[:, 1])
    n = np.maximum(length.astype(int), 2)
    seg = np.repeat(np.arange(len(segs)), n)
    t = np.concatenate([np.linspace(0.0, 1.0, k) for k in n])
    p = segs[seg, :2] + t[:, None] * (segs[seg, 2:] - segs[seg, :2])
    d = (segs[:, 2:] - segs[:, :2]) / length[:, None]
    nrm = np.column_stack([-d[:, 1], d[:, 0]])[seg]
    offs = np.arange(-reach, reach + 1e-9, 0.5)
    m = _sample(mag, p[:, None, :] + offs[None, :, None] * nrm[:, None, :])
    j = np.clip(np.argmax(m, 1), 1, len(offs) - 2)
    r = np.arange(len(p))
    a, b, c = m[r, j - 1], m[r, j], m[r, j + 1]
    den = a - 2 * b + c
    sub = np.where(den < -1e-6, 0.5 * (a - c) / np.where(den < -1e-6, den, -1.0), 0.0)
    q = p + (offs[j] + 0.5 * np.clip(sub, -0.5, 0.5))[:, None] * nrm + 0.5
    along = t * length[seg]
    keep = (b > 0) & (along >= trim) & (along <= length[seg] - trim)
    return np.split(q[keep], np.cumsum(np.bincount(seg[keep], minlength=len(segs)))[:-1])


def _sample(img: Array, xy: Array) -> Array:
    """Bilinear samples of img at xy [..., 2] (cv2.remap keeps each map side below 32767)."""
    shape = xy.shape[:-1]
    flat = xy.reshape(-1, 2).astype(np.float32)
    cols = 1024
    rows = -(-len(flat) // cols)
    pad = np.zeros((rows * cols, 2), np.float32)
    pad[: len(flat)] = flat
    out = cv2.remap(img, pad[:, 0].reshape(rows, cols), pad[:, 1].reshape(rows, cols), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE)
    return out.ravel()[: len(flat)].reshape(shape)


def _links(segs: Array, gap: float, turn_deg: float) -> list[tuple[int, int]]:
    """Endpoint pairs (endpoint e is segment e % N, its start for e < N, its end otherwise) of
    different segments that continue each other: within gap px, directions turning by at most
    turn_deg, and the second endpoint close to the first segment's line. Best (shortest) first."""
    n = len(segs)
    ends = np.concatenate([segs[:, :2], segs[:, 2:]])
    d = segs[:, 2:] - segs[:, :2]
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    out_dir = np.concatenate([-d, d])  # pointing away from the segment at each endpoint
    pairs = cKDTree(ends).query_pairs(gap, output_type="ndarray")
    if len(pairs) == 0:
        return []
    e1, e2 = pairs[:, 0], pairs[:, 1]
    v = ends[e2] - ends[e1]
    dist = np.linalg.norm(v, axis=1)
    o1 = out_dir[e1]
    lateral = np.abs(v[:, 0] * o1[:, 1] - v[:, 1] * o1[:, 0])
    ok = ((e1 % n) != (e2 % n)) & (np.sum(o1 * out_dir[e2], 1) < -np.cos(np.radians(turn_deg))) & (lateral <= 2.0 + 0.1 * dist)
    order = np.argsort((dist + 5.0 * lateral)[ok], kind="stable")
    return list(zip(e1[ok][order].tolist(), e2[ok][order].tolist()))


def _chain(pts: list[Array], links: list[tuple[int, int]], max_rms: float) -> list[Array]:
    """Segments joined along links (each endpoint used once) while the joined points stay one
    circle within max_rms px. Returns the points of every chain."""
    n = len(pts)
    parent = list(range(n))
    chains = dict(enumerate(pts))  # root -> the chain's points
    used: set[int] = set()

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for e1, e2 in links:
        if e1 in used or e2 in used:
            continue
        ri, rj = find(e1 % n), find(e2 % n)
        if ri == rj:
            continue
        joined = np.concatenate([chains[ri], chains[rj]])
        if _circle_rms(joined)[0] > max_rms:
            continue
        used.update((e1, e2))
        parent[rj] = ri
        chains[ri] = joined
        del chains[rj]
    return list(chains.values())


def _circle_rms(p: Array) -> tuple[float, float]:
    """RMS geometric residual (px) of an algebraic circle/line fit, and the chain's extent (px)."""
    if len(p) < 4:
        return float("inf"), 0.0
    m = p.mean(0)
    sc = max(np.abs(p - m).max(), 1e-9)
    q = (p - m) / sc
    A = np.column_stack([np.sum(q**2, 1), q, np.ones(len(q))])
    _, _, Vt = np.linalg.svd(A, full_matrices=False)
    d, a, b, c = Vt[-1]
    g = A @ Vt[-1]
    grad = np.hypot(2 * d * q[:, 0] + a, 2 * d * q[:, 1] + b)
    r = g / np.maximum(grad, 1e-12) * sc
    extent = float(np.ptp(p @ np.linalg.svd(p - m, full_matrices=False)[2][0]))
    return float(np.sqrt(np.mean(r**2))), extent
