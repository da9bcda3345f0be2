"""Robust joint refinement of a pair's clock mapping (rate, offset) and model on the
spline-interpolated correspondences, alternating with re-association."""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from webcam3d.geometry import hartley, rank2, sampson, transfer_error
from webcam3d.sync.associate import _associate
from webcam3d.sync.conf import SyncConf
from webcam3d.sync.parallax import parallax_F
from webcam3d.sync.samples import Samples, Segment

Array = np.ndarray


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
    for _ in range(conf.refine_iters):
        i, k, xb, d = _assoc(sa, segs_b, rate, offset, M, kind, allowed, H)
        inl = d < gate
        if inl.sum() < 8:
            break
        p, Mof, sigma, cov = _refine_step(sa, segs_b, i[inl], k[inl], xb[inl], rate, offset, M, conf, fix_model,
                                          kind, H, gate)
        moved = abs(p[1] - offset) + abs(p[0] - rate) * max(float(np.abs(sa.t).max()), 1.0)
        rate, offset = float(p[0]), float(p[1])
        if not fix_model and kind == "P":
            M = p[2:5] / np.linalg.norm(p[2:5])
        elif not fix_model:
            M = Mof(p)
            M = rank2(M) if kind == "F" else M / np.linalg.norm(M)
        if np.isfinite(sigma):
            gate = float(np.clip(4.0 * sigma, 0.5, 2.0 * thr))
        if moved < 1e-5:
            break
    i, k, xb, d = _assoc(sa, segs_b, rate, offset, M, kind, allowed, H)
    return dict(rate=rate, offset=offset, model=M, cov=cov, sigma_px=sigma, i=i, k=k, d=d,
                n_inliers=int((d < thr).sum()), F=parallax_F(M, H) if kind == "P" else (M if kind == "F" else None))


def _assoc(sa: Samples, segs_b: list[Segment], rate: float, offset: float, M: Array, kind: str,
           allowed: set[tuple[int, int]] | None, H: Array | None):
    """_associate under the model M of `kind` (kind "P": the epipole M with the static H)."""
    if kind == "P":
        return _associate(sa, segs_b, rate, offset, parallax_F(M, H), "F", allowed)
    return _associate(sa, segs_b, rate, offset, M, kind, allowed)


def _refine_step(sa: Samples, segs_b: list[Segment], i: Array, k: Array, xbi: Array, rate: float, offset: float,
                 M: Array, conf: SyncConf, fix_model: bool, kind: str, H: Array | None,
                 gate: float) -> tuple[Array, Callable[[Array], Array], float, Array]:
    """One robust least-squares fit on the gated associations (i, k, xbi): (parameters p, the
    model as a function of p, residual scale sigma (px), covariance [2 x 2] of rate, offset)."""
    if len(i) > conf.refine_max_samples:  # even subset: the fit's cost grows with the samples
        sub = np.linspace(0, len(i) - 1, conf.refine_max_samples).astype(int)
        i, k, xbi = i[sub], k[sub], xbi[sub]
    xa = sa.xy[i]
    Ta, Tb = hartley(xa), hartley(xbi)
    if kind == "P":
        Mn = np.eye(3)
    else:
        Mn = np.linalg.inv(Tb).T @ M @ np.linalg.inv(Ta) if kind == "F" else Tb @ M @ np.linalg.inv(Ta)
        Mn /= np.linalg.norm(Mn)
    xb_at = _splines_at(segs_b, sa.t[i], k)
    Mof, s0 = _model_of(kind, fix_model, M, H, Ta, Tb, Mn)

    def res(p):
        if kind in ("F", "P"):
            r = sampson(Mof(p), xa, xb_at(p))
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
    p, J = _solve(res, p0, rate, conf.refine_rate, gate)
    nres = len(xa) * (2 if kind == "H" else 1)
    r = res(p)[:nres]
    good = np.abs(r) < conf.inlier_px
    sigma = 1.4826 * np.median(np.abs(r[good])) if good.sum() > 8 else np.nan
    Jg = J[:nres][good]
    C = np.linalg.pinv(Jg.T @ Jg) * sigma**2
    return p, Mof, sigma, C[:2, :2]


def _splines_at(segs_b: list[Segment], ta: Array, k: Array) -> Callable[[Array], Array]:
    """xb(p) [N x 2]: b's spline of each row (segment k [N]) at the mapped time p[0] ta + p[1]
    (clipped to the segment)."""
    uk, inv = np.unique(k, return_inverse=True)
    by_seg = np.argsort(inv, kind="stable")  # rows of each segment of b: by_seg[cut[n]:cut[n + 1]]
    cut = np.searchsorted(inv[by_seg], np.arange(len(uk) + 1))

    def xb_at(p):
        tb = p[0] * ta + p[1]
        out = np.empty((len(ta), 2))
        for n_, kk in enumerate(uk):
            m = by_seg[cut[n_]:cut[n_ + 1]]
            sg = segs_b[kk]
            out[m] = sg.spline(np.clip(tb[m], sg.t0, sg.t1))
        return out
    return xb_at


def _model_of(kind: str, fix_model: bool, M: Array, H: Array | None, Ta: Array, Tb: Array,
              Mn: Array) -> tuple[Callable[[Array], Array], float]:
    """The model as a function of the parameters p (rate, offset, model parameters), and the log
    singular-value ratio s0 that starts a kind "F" model. F is rank 2 by construction:
    (R_u U0) diag(1, e^s, 0) (R_v V0)^T around the SVD of the normalised model Mn; H is its nine
    normalised entries; P its epipole."""
    U0, S0, V0t = np.linalg.svd(Mn)
    U0 = U0 * np.sign(np.linalg.det(U0))
    V0t = V0t * np.sign(np.linalg.det(V0t))
    s0 = np.log(max(S0[1] / S0[0], 1e-9))

    def Mof(p):
        if fix_model:
            return parallax_F(M, H) if kind == "P" else M
        if kind == "P":
            return parallax_F(p[2:5], H)
        if kind == "F":
            Fn_ = (
                Rotation.from_rotvec(p[2:5]).as_matrix() @ U0 @ np.diag([1.0, np.exp(p[8]), 0.0])
                @ V0t @ Rotation.from_rotvec(p[5:8]).as_matrix().T
            )
            return Tb.T @ Fn_ @ Ta
        return np.linalg.inv(Tb) @ p[2:].reshape(3, 3) @ Ta
    return Mof, s0


def _solve(res: Callable[[Array], Array], p0: Array, rate: float, refine_rate: bool,
           gate: float) -> tuple[Array, Array]:
    """Cauchy-loss least squares of res from p0: (p, Jacobian); without refine_rate the rate stays
    at `rate` (its Jacobian column zero)."""
    if refine_rate:
        sol = least_squares(res, p0, loss="cauchy", f_scale=gate / 4, x_scale="jac")
        return sol.x, sol.jac
    sol = least_squares(lambda q: res(np.r_[rate, q]), p0[1:], loss="cauchy", f_scale=gate / 4, x_scale="jac")
    return np.r_[rate, sol.x], np.column_stack([np.zeros(len(sol.fun)), sol.jac])
