"""Line arcs of a grey image for the single-view calibration: edge chains of slowly turning
tangent, each a clean circular arc in the distorted image (under the division model a straight
scene line images to a circle)."""

from __future__ import annotations

import cv2
import numpy as np

from webcam3d.calib.options import SingleViewConf

Array = np.ndarray


def detect_arcs(gray: Array, conf: SingleViewConf = SingleViewConf()) -> list[Array]:
    """Edge chains of slowly turning tangent, each a clean circular arc in the distorted image.

    gray: [H x W] uint8. Returns a list of [M_i x 2] arrays of pixel coordinates (COLMAP
    convention, pixel centres at +0.5)."""
    if gray.ndim != 2:
        raise ValueError(f"detect_arcs: expected a grey image [H x W], got shape {gray.shape}")
    h, w = gray.shape
    size = max(w, h) / 1000.0
    g = cv2.GaussianBlur(gray, (0, 0), conf.blur_sigma) if conf.blur_sigma > 0 else gray
    edges = cv2.Canny(g, conf.canny_low, conf.canny_high, L2gradient=True) > 0
    gx = cv2.Sobel(g.astype(np.float32), cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g.astype(np.float32), cv2.CV_32F, 0, 1, ksize=3)
    theta = np.mod(np.arctan2(gy, gx), np.pi)  # edge normal angle in [0, pi)
    min_px = max(15, int(conf.min_arc_px * max(size, 0.5)))
    sets = [_orientation_chains(edges, theta, gx, gy, off, min_px, conf) for off in (0.0, 0.5)]
    out = []
    for p in _deduplicate(sets):
        if len(p) < min_px:
            continue
        # trim the chain ends (junctions and corners bend the edge there)
        m = p.mean(0)
        t = (p - m) @ np.linalg.svd(p - m, full_matrices=False)[2][0]
        p = p[(t > t.min() + conf.trim_px) & (t < t.max() - conf.trim_px)]
        if len(p) < min_px:
            continue
        rms, extent = _circle_rms(p)
        if rms <= conf.max_arc_rms_px and extent >= 0.8 * min_px:
            out.append(p)
    return out


def _orientation_chains(edges: Array, theta: Array, gx: Array, gy: Array, off: float, min_px: int,
                        conf: SingleViewConf) -> tuple[Array, list[Array]]:
    """Connected edge pixels of one normal-angle bin (bins shifted by off bins), at least min_px
    each: (label image [H x W], 0 = none, chain i + 1; sub-pixel points [M_i x 2] per chain)."""
    h, w = edges.shape
    nb = conf.orientation_bins
    lab = np.zeros((h, w), np.int32)
    binned = np.floor(theta / np.pi * nb + off).astype(int) % nb
    n_comps = 0
    for b in range(nb):
        m = (edges & (binned == b)).astype(np.uint8)
        if conf.bridge_px > 0:  # bridge small gaps (junctions) along a chain, label only edge pixels
            k = 2 * int(conf.bridge_px) + 1
            mc = cv2.morphologyEx(m, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
            n, lb, stats, _ = cv2.connectedComponentsWithStats(mc, connectivity=8)
            lb = lb * m
        else:
            n, lb, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        big = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] >= min_px)
        big = big[big > 0]
        if len(big) == 0:
            continue
        remap = np.zeros(n, np.int32)
        remap[big] = np.arange(n_comps + 1, n_comps + 1 + len(big))
        sel = remap[lb]
        lab = np.where(sel > 0, sel, lab)
        n_comps += len(big)
    ys, xs = np.nonzero(lab)
    ids = lab[ys, xs] - 1
    order = np.argsort(ids, kind="stable")
    ids, xs, ys = ids[order], xs[order], ys[order]
    cuts = np.flatnonzero(np.diff(ids)) + 1
    return lab, np.split(_subpixel(xs, ys, gx, gy), cuts)


def _deduplicate(sets: list[tuple[Array, list[Array]]]) -> list[Array]:
    """Chains of the two offset quantisations, the larger of overlapping ones kept."""
    (labA, ptsA), (labB, ptsB) = sets
    keepA = np.ones(len(ptsA), bool)
    keepB = np.ones(len(ptsB), bool)
    for j, p in enumerate(ptsB):
        ij = (p - 0.5).astype(int)
        ids = labA[ij[:, 1], ij[:, 0]]
        ids = ids[ids > 0] - 1
        if len(ids) == 0:
            continue
        i = np.bincount(ids).argmax()
        if np.sum(ids == i) > 0.5 * min(len(p), len(ptsA[i])):
            if len(ptsA[i]) >= len(p):
                keepB[j] = False
            else:
                keepA[i] = False
    return [p for p, k in zip(ptsA, keepA) if k] + [p for p, k in zip(ptsB, keepB) if k]


def _subpixel(xs: Array, ys: Array, gx: Array, gy: Array) -> Array:
    """Edge pixels moved along the gradient to the parabolic peak of the gradient magnitude.
    Returns [N x 2] pixel coordinates (COLMAP convention)."""
    mag = np.hypot(gx, gy).astype(np.float32)
    g0 = mag[ys, xs]
    nx = gx[ys, xs] / np.maximum(g0, 1e-6)
    ny = gy[ys, xs] / np.maximum(g0, 1e-6)

    def sample(dx, dy):
        # cv2.remap needs maps below 32767 per side: lay the N samples out as [ceil(N/1024) x 1024]
        n = len(xs)
        cols = 1024
        rows = (n + cols - 1) // cols
        mx = np.zeros(rows * cols, np.float32)
        my = np.zeros(rows * cols, np.float32)
        mx[:n], my[:n] = xs + dx, ys + dy
        out = cv2.remap(mag, mx.reshape(rows, cols), my.reshape(rows, cols), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        return out.ravel()[:n]

    if len(xs) == 0:
        return np.zeros((0, 2))
    gm, gp = sample(-nx, -ny), sample(nx, ny)
    den = gm - 2 * g0 + gp
    off = np.where(den < -1e-6, 0.5 * (gm - gp) / np.where(den < -1e-6, den, -1.0), 0.0)
    off = np.clip(off, -0.5, 0.5)
    return np.column_stack([xs + off * nx, ys + off * ny]) + 0.5


def _circle_rms(p: Array) -> tuple[float, float]:
    """RMS geometric residual (px) of an algebraic circle/line fit, and the chain's extent (px)."""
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
