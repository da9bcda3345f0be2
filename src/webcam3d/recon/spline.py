"""Uniform cubic B-splines for 3D trajectories.

A spline is defined by its start time `t0` (s, reference clock), knot spacing `h` (s) and
control points `ctrl` [n x 3] (metres). It is valid on [t0, t0 + (n - 3) h]; a time t falls in
segment `i = floor((t - t0) / h)` and is a blend of control points i .. i + 3.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

Array = np.ndarray


@dataclass
class Spline:
    t0: float
    h: float
    ctrl: Array  # [n x 3]

    @property
    def n(self) -> int:
        return len(self.ctrl)

    @property
    def t_end(self) -> float:
        return self.t0 + (self.n - 3) * self.h

    def evaluate(self, t: Array) -> Array:
        """Positions [N x 3] at times t [N] (clamped to the valid range)."""
        idx, B, _ = basis(t, self.t0, self.h, self.n)
        return np.einsum("nk,nkd->nd", B, self.ctrl[idx])

    def velocity(self, t: Array) -> Array:
        idx, _, dB = basis(t, self.t0, self.h, self.n)
        return np.einsum("nk,nkd->nd", dB, self.ctrl[idx])

    def contains(self, t: Array) -> Array:
        t = np.asarray(t, float)
        return (t >= self.t0) & (t <= self.t_end)


def basis(t: Array, t0: float, h: float, n: int) -> tuple[Array, Array, Array]:
    """Cubic uniform B-spline basis at times t [N].

    Returns (idx [N x 4] control-point indices, B [N x 4] weights, dB [N x 4] d weights / dt).
    Times outside the valid range are clamped to it (weights at the end, zero derivative).
    """
    t = np.atleast_1d(np.asarray(t, float))
    u = (t - t0) / h
    nseg = n - 3
    if nseg < 1:
        raise ValueError(f"spline needs at least 4 control points, has {n}")
    outside = (u < 0) | (u > nseg)
    u = np.clip(u, 0.0, nseg)
    seg = np.minimum(np.floor(u).astype(np.int64), nseg - 1)
    s = u - seg
    s2, s3 = s * s, s * s * s
    B = np.stack([(1 - s) ** 3, 3 * s3 - 6 * s2 + 4, -3 * s3 + 3 * s2 + 3 * s + 1, s3], axis=1) / 6.0
    dB = np.stack([-3 * (1 - s) ** 2, 9 * s2 - 12 * s, -9 * s2 + 6 * s + 3, 3 * s2], axis=1) / (6.0 * h)
    dB[outside] = 0.0
    idx = seg[:, None] + np.arange(4)[None, :]
    return idx, B, dB


def second_difference_matrix(n: int) -> Array:
    """[(n-2) x n] matrix D with (D c)_i = c_i - 2 c_{i+1} + c_{i+2}."""
    D = np.zeros((max(n - 2, 0), n))
    for i in range(n - 2):
        D[i, i : i + 3] = (1.0, -2.0, 1.0)
    return D


def fit_spline(t: Array, X: Array, h: float, smooth: float = 1e-3, t0: float | None = None,
               t_end: float | None = None, weights: Array | None = None) -> Spline:
    """Least-squares cubic B-spline through points X [N x 3] at times t [N].

    smooth: weight of the second-difference penalty on control points (regularises gaps).
    """
    t = np.asarray(t, float)
    X = np.asarray(X, float)
    if len(t) != len(X) or X.ndim != 2 or X.shape[1] != 3:
        raise ValueError(f"fit_spline: t {t.shape} and X {X.shape} must be [N] and [N x 3]")
    if len(t) < 2:
        raise ValueError("fit_spline: need at least two samples")
    t0 = float(t.min()) if t0 is None else float(t0)
    t_end = float(t.max()) if t_end is None else float(t_end)
    nseg = max(1, int(np.ceil((t_end - t0) / h - 1e-9)))
    n = nseg + 3
    idx, B, _ = basis(t, t0, h, n)
    w = np.ones(len(t)) if weights is None else np.asarray(weights, float)
    A = sp.csr_matrix((B.ravel(), (np.repeat(np.arange(len(t)), 4), idx.ravel())), shape=(len(t), n))
    D = sp.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(max(n - 2, 1), n))
    W = sp.diags(w)
    lhs = (A.T @ W @ A + smooth * (D.T @ D) + 1e-9 * sp.eye(n)).tocsc()
    rhs = A.T @ (X * w[:, None])
    ctrl = np.column_stack([spla.spsolve(lhs, rhs[:, d]) for d in range(3)])
    return Spline(t0, float(h), ctrl)
