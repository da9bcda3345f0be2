"""Projective geometry shared by every stage: the division distortion model, Sampson
distances, Hartley normalisation, rank-2 projection, DLT homographies and cross-product
matrices.

Conventions (DESIGN.md): x_u = x_d / (1 + k r_d^2) in focal-normalised coordinates; pixel
centres at +0.5 (COLMAP); F maps a to b: x_b^T F x_a = 0.
"""

from __future__ import annotations

import cv2
import numpy as np

Array = np.ndarray


# ---------------------------------------------------------------- distortion model
def undistort_normalized(xd: Array, k: float) -> Array:
    """Division model: x_u = x_d / (1 + k r_d^2). xd: [N x 2]."""
    xd = np.asarray(xd, float)
    r2 = np.sum(xd**2, axis=-1, keepdims=True)
    return xd / (1.0 + k * r2)


def distort_normalized(xu: Array, k: float) -> Array:
    """Inverse of undistort_normalized. Points with no real preimage become NaN.

    r_u = r_d / (1 + k r_d^2)  =>  k r_u r_d^2 - r_d + r_u = 0, smallest positive root.
    """
    xu = np.asarray(xu, float)
    ru = np.linalg.norm(xu, axis=-1, keepdims=True)
    if k == 0.0:
        return xu.copy()
    disc = 1.0 - 4.0 * k * ru**2
    with np.errstate(invalid="ignore", divide="ignore"):
        # numerically stable form of (1 - sqrt(disc)) / (2 k r_u): 2 r_u / (1 + sqrt(disc))
        rd = 2.0 * ru / (1.0 + np.sqrt(disc))
        scale = np.where(ru > 0, rd / np.where(ru > 0, ru, 1.0), 1.0)
    scale = np.where(disc >= 0, scale, np.nan)
    return xu * scale


def undistort_image(image: Array, k: float, centre: tuple[float, float], scale_in: float,
                    scale_out: float | None = None, border=0) -> Array:
    """Resample a division-model image to the pinhole image of the same size.

    A distorted pixel p has normalised coordinates (p - centre) / scale_in, distortion k;
    the output pixel q shows the ray (q - centre) / scale_out (default scale_in: same focal).
    Pixels without a preimage get `border`."""
    h, w = image.shape[:2]
    cx, cy = centre
    o = scale_in if scale_out is None else scale_out
    u, v = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    xu = np.column_stack([(u.ravel() - cx) / o, (v.ravel() - cy) / o])
    xd = distort_normalized(xu, k)
    mx = (xd[:, 0] * scale_in + cx - 0.5).reshape(h, w).astype(np.float32)  # remap samples at
    my = (xd[:, 1] * scale_in + cy - 0.5).reshape(h, w).astype(np.float32)  # integer centres
    mx[~np.isfinite(mx)] = -1
    my[~np.isfinite(my)] = -1
    return cv2.remap(image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=border)


# ---------------------------------------------------------------- epipolar errors
def sampson_from_gradients(g: Array, ga: Array, gb: Array) -> Array:
    """Signed first-order distance g / |grad g| of a residual g [...] with gradients ga, gb
    [... x 2] with respect to the two observed points."""
    den = ga[..., 0] ** 2 + ga[..., 1] ** 2 + gb[..., 0] ** 2 + gb[..., 1] ** 2
    return g / np.sqrt(np.maximum(den, 1e-300))


def sampson(F: Array, xa: Array, xb: Array) -> Array:
    """Signed Sampson distance (units of the points) of xa [N x 2] -> xb [N x 2] under
    x_b^T F x_a = 0."""
    Fa = xa @ F[:, :2].T + F[:, 2]
    Ftb = xb @ F[:2, :] + F[2, :]
    g = np.sum(xb * Fa[:, :2], axis=1) + Fa[:, 2]
    return sampson_from_gradients(g, Fa[:, :2], Ftb[:, :2])


def sampson_distance(F: Array, xa: Array, xb: Array) -> Array:
    """|Sampson distance| of correspondences xa [N x 2] -> xb [N x 2] under x_b^T F x_a = 0."""
    return np.abs(sampson(F, xa, xb))


# ---------------------------------------------------------------- matrices
def skew(v: Array) -> Array:
    """Cross-product matrix: [3] -> [3 x 3], or [N x 3] -> [N x 3 x 3]; skew(v) @ w = v x w."""
    v = np.asarray(v, float)
    Z = np.zeros(v.shape[:-1] + (3, 3))
    Z[..., 0, 1], Z[..., 0, 2] = -v[..., 2], v[..., 1]
    Z[..., 1, 0], Z[..., 1, 2] = v[..., 2], -v[..., 0]
    Z[..., 2, 0], Z[..., 2, 1] = -v[..., 1], v[..., 0]
    return Z


def hartley(x: Array) -> Array:
    """Hartley normalisation T [3 x 3] of points x [N x 2]: centroid to 0, mean radius sqrt 2."""
    c = x.mean(0)
    s = np.sqrt(2) / max(np.mean(np.linalg.norm(x - c, axis=1)), 1e-9)
    return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])


def rank2(F: Array) -> Array:
    """Closest rank-2 matrix (Frobenius) to F, scaled to unit norm."""
    U, S, Vt = np.linalg.svd(F)
    F = U @ np.diag([S[0], S[1], 0.0]) @ Vt
    return F / np.linalg.norm(F)


# ---------------------------------------------------------------- homographies
def apply_homography(H: Array, x: Array) -> Array:
    """H [3 x 3] applied to points x [N x 2] -> [N x 2] (NaN/inf at the line at infinity)."""
    h = x @ H[:, :2].T + H[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        return h[:, :2] / h[:, 2:3]


def transfer_error(H: Array, xa: Array, xb: Array) -> Array:
    """Transfer residual x_b - H(x_a) [N x 2] (px of b) of x_b ~ H x_a."""
    return xb - apply_homography(H, xa)


def _dlt_rows(a: Array, b: Array, o: Array) -> Array:
    """The two DLT equations per point of x_b ~ H x_a ([..., P] -> [..., 2P x 9]); o is 1 for
    real points, 0 for padding."""
    z = np.zeros_like(o)
    return np.concatenate([
        np.stack([-a[..., 0], -a[..., 1], -o, z, z, z, b[..., 0] * a[..., 0], b[..., 0] * a[..., 1], b[..., 0] * o], -1),
        np.stack([z, z, z, -a[..., 0], -a[..., 1], -o, b[..., 1] * a[..., 0], b[..., 1] * a[..., 1], b[..., 1] * o], -1),
    ], axis=-2)


def homography_dlt(xa: Array, xb: Array) -> Array | None:
    """Normalised DLT homography x_b ~ H x_a from >= 4 points [N x 2]; None if degenerate."""
    if len(xa) < 4:
        return None
    Ta, Tb = hartley(xa), hartley(xb)
    a = xa @ Ta[:2, :2].T + Ta[:2, 2]
    b = xb @ Tb[:2, :2].T + Tb[:2, 2]
    _, S, Vt = np.linalg.svd(_dlt_rows(a, b, np.ones(len(a))), full_matrices=False)
    if S[-2] < 1e-9 * S[0]:
        return None
    H = np.linalg.inv(Tb) @ Vt[-1].reshape(3, 3) @ Ta
    return H / H[2, 2] if abs(H[2, 2]) > 1e-12 and np.all(np.isfinite(H)) else None


def _padded_hartley(X: Array, m: Array, nn: Array) -> tuple[Array, Array, Array]:
    """Hartley normalisation of K zero-padded point sets X [K x P x 2] (mask m [K x P],
    counts nn [K x 1]): normalised points, centres c [K x 2], scales s [K]."""
    c = X.sum(1) / nn
    r = np.linalg.norm(X - c[:, None], axis=2) * m
    s = np.sqrt(2) / np.maximum(r.sum(1) / nn[:, 0], 1e-9)
    return (X - c[:, None]) * s[:, None, None] * m[:, :, None], c, s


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
    a, ca, sa_ = _padded_hartley(A_, m, nn)
    b, cb, sb = _padded_hartley(B_, m, nn)
    _, S, Vt = np.linalg.svd(_dlt_rows(a, b, m.astype(float)), full_matrices=False)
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
