"""F together with one division distortion per camera from 12 correspondences, and the
distorted Sampson error of that model (scaled coordinates, see webcam3d.calib.coords).

Epipolar constraint (q_u_b, 1)^T F_n (q_u_a, 1) = 0 on the lifted points (q, 1 + lam |q|^2).
The 12-point linearisation (D1 + lam_a D2) v = 0 with v = (F11..F33, lam_b F31, lam_b F32,
lam_b F33): D2 has four non-zero columns, so the generalised eigenproblem reduces to a 4 x 4
eigenproblem (vectorised over RANSAC samples). It is exact for noise-free data.
"""

from __future__ import annotations

import numpy as np

from webcam3d.calib.coords import lift

Array = np.ndarray

SAMPLE_SIZE = 12
_S = np.array([2, 5, 8, 11])  # columns of D2 that are not zero: F13, F23, F33, lam_b F33


def _design(qa: Array, qb: Array) -> tuple[Array, Array]:
    """Rows of D1 [..., N x 12] and the four non-zero columns of D2 [..., N x 4]."""
    xa, ya = qa[..., 0], qa[..., 1]
    xb, yb = qb[..., 0], qb[..., 1]
    ra2, rb2 = xa**2 + ya**2, xb**2 + yb**2
    one = np.ones_like(xa)
    ha = np.stack([xa, ya, one], -1)
    hb = np.stack([xb, yb, one], -1)
    kron = (hb[..., :, None] * ha[..., None, :]).reshape(*xa.shape, 9)
    d1 = np.concatenate([kron, np.stack([rb2 * xa, rb2 * ya, rb2], -1)], -1)
    d2 = np.stack([ra2 * xb, ra2 * yb, ra2, ra2 * rb2], -1)
    return d1, d2


def _no_solution() -> tuple[Array, Array, Array, Array]:
    return np.zeros((0, 3, 3)), np.zeros(0), np.zeros(0), np.zeros(0, int)


def solve_12pt(qa: Array, qb: Array) -> tuple[Array, Array, Array, Array]:
    """All real solutions of the 12-point problem for a batch of samples.

    qa, qb: [B x 12 x 2] scaled distorted coordinates (see module docstring).
    Returns F_n [M x 3 x 3] (unit Frobenius norm), lam_a [M], lam_b [M], sample index [M].
    """
    qa, qb = np.asarray(qa, float), np.asarray(qb, float)
    if qa.ndim == 2:
        qa, qb = qa[None], qb[None]
    if qa.shape != qb.shape or qa.shape[-2:] != (SAMPLE_SIZE, 2):
        raise ValueError(f"solve_12pt: expected [B x 12 x 2] pairs, got {qa.shape} and {qb.shape}")
    d1, d2 = _design(qa, qb)
    cond = np.linalg.cond(d1)
    good = np.isfinite(cond) & (cond < 1e12)
    if not good.any():
        return _no_solution()
    idx_b = np.flatnonzero(good)
    C = np.linalg.solve(d1[good], d2[good])  # [B x 12 x 4]; v = C v_S / mu, mu = -1 / lam_a
    mu, w = np.linalg.eig(C[:, _S, :])  # [B x 4], [B x 4 x 4]
    real = (np.abs(mu.imag) <= 1e-8 * np.maximum(np.abs(mu), 1e-300)) & (np.abs(mu.real) > 1e-12)
    bi, ei = np.nonzero(real)
    if len(bi) == 0:
        return _no_solution()
    mu_r = mu[bi, ei].real
    vS = w[bi, :, ei].real  # [M x 4]
    v = np.einsum("mij,mj->mi", C[bi], vS) / mu_r[:, None]
    lam_a = -1.0 / mu_r
    F = v[:, :9].reshape(-1, 3, 3)
    f3 = F[:, 2, :]
    lam_b = np.sum(v[:, 9:] * f3, axis=1) / np.maximum(np.sum(f3**2, axis=1), 1e-300)
    F = F / np.linalg.norm(F, axis=(1, 2), keepdims=True)
    return F, lam_a, lam_b, idx_b[bi]


def sampson_distorted(F: Array, lam_a: Array, lam_b: Array, qa: Array, qb: Array, sa: float = 1.0, sb: float = 1.0) -> Array:
    """Sampson error (in pixels if sa, sb are the scales) w.r.t. the *distorted* coordinates.

    F: [3 x 3] or [M x 3 x 3]; lam_a, lam_b: scalars or [M]; qa, qb: [N x 2].
    Returns [N] or [M x N].
    """
    F = np.asarray(F, float)
    batch = F.ndim == 3
    if not batch:
        F, lam_a, lam_b = F[None], np.atleast_1d(lam_a), np.atleast_1d(lam_b)
    lam_a = np.asarray(lam_a, float)[:, None]
    lam_b = np.asarray(lam_b, float)[:, None]
    ua = lift(qa[None], lam_a)  # [M x N x 3]
    ub = lift(qb[None], lam_b)
    Fua = np.einsum("mij,mnj->mni", F, ua)
    Ftub = np.einsum("mji,mnj->mni", F, ub)
    g = np.sum(ub * Fua, axis=-1)
    # d g / d q_a = (F^T u_b)_{1,2} + (F^T u_b)_3 * 2 lam_a q_a  (per scaled unit -> / s for px)
    ga = (Ftub[..., :2] + Ftub[..., 2:3] * 2.0 * lam_a[..., None] * qa[None]) / sa
    gb = (Fua[..., :2] + Fua[..., 2:3] * 2.0 * lam_b[..., None] * qb[None]) / sb
    # |g| / |grad g| as geometry.sampson_from_gradients, with the squared gradient summed per
    # point first: the calibration's outputs depend on this rounding bit for bit
    den = np.sqrt(np.sum(ga**2, -1) + np.sum(gb**2, -1))
    err = np.abs(g) / np.maximum(den, 1e-300)
    return err if batch else err[0]
