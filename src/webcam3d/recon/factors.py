"""Vectorised GTSAM factors with analytic Jacobians: static and spline reprojection.

Variables (GTSAM keys, see `keys`):
- Pose3 `cam_from_world` per camera (tangent [omega, v], right perturbation T * Exp(xi));
- Vector4 intrinsics per camera [f, cx, cy, k] (COLMAP SIMPLE_DIVISION order);
- Vector2 sync per non-reference camera [alpha, beta]: t = alpha * frame + beta (s);
- Point3 per static point; Point3 per spline control point.

Every factor is a `gtsam.CustomFactor` whose error function is a pure function bound with
functools.partial; it fills Jacobians only when asked. Residuals are in pixels divided by
`sigma_px` and carry a per-observation robust (Huber or Cauchy) weight computed inside the
factor as a square-root robust residual (0.5 |e|^2 = rho(|r|), with its exact Jacobian; see
`robustify`), so one factor can hold many observations without one outlier down-weighting
all of them, and Gauss-Newton minimises the true robust cost.

In a graph (webcam3d.recon.graph) the factors are small (one static point; one camera and two
knot spans of a spline) so that GTSAM sees the true sparsity, and take their numbers from a
`webcam3d.recon.batch.Batch` evaluated once per Values; on any other Values they compute
them themselves (the path the Jacobian tests check).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache, partial

import gtsam
import numpy as np

from webcam3d.geometry import skew
from webcam3d.recon.spline import basis

Array = np.ndarray


# ---------------------------------------------------------------- keys
def pose_key(i: int) -> int:
    return gtsam.symbol("x", i)


def intr_key(i: int) -> int:
    return gtsam.symbol("k", i)


def sync_key(i: int) -> int:
    return gtsam.symbol("s", i)


def point_key(j: int) -> int:
    return gtsam.symbol("p", j)


def ctrl_key(spline: int, j: int) -> int:
    """Control point j of spline `spline` (up to 100000 control points per spline)."""
    return gtsam.symbol("c", spline * 100000 + j)


# ---------------------------------------------------------------- projection
def project(R: Array, t: Array, intr: Array, X: Array, jac: bool = False):
    """Project world points X [N x 3] with cam_from_world (R, t) and intrinsics [f, cx, cy, k].

    Returns uv [N x 2] distorted pixels and, if jac, (J_pose [N x 2 x 6] w.r.t. the Pose3
    tangent [omega, v], J_intr [N x 2 x 4], J_X [N x 2 x 3]). Points behind the camera are
    clamped to a small positive depth (their residuals are large and get rejected).
    """
    f, cx, cy, k = intr
    Xc = X @ R.T + t
    z = np.maximum(Xc[:, 2], 1e-6)
    xu = Xc[:, :2] / z[:, None]
    ru2 = np.sum(xu * xu, axis=1)
    D = np.sqrt(np.maximum(1.0 - 4.0 * k * ru2, 1e-12))
    s = 2.0 / (1.0 + D)
    xd = xu * s[:, None]
    uv = f * xd + np.array([cx, cy])
    if not jac:
        return uv
    n = len(X)
    ds_dru2 = 4.0 * k / (D * (1.0 + D) ** 2)
    ds_dk = 4.0 * ru2 / (D * (1.0 + D) ** 2)
    dxd_dxu = s[:, None, None] * np.eye(2)[None] + 2.0 * ds_dru2[:, None, None] * xu[:, :, None] * xu[:, None, :]
    dxu_dXc = np.zeros((n, 2, 3))
    dxu_dXc[:, 0, 0] = 1.0 / z
    dxu_dXc[:, 1, 1] = 1.0 / z
    dxu_dXc[:, :, 2] = -xu / z[:, None]
    duv_dXc = f * np.einsum("nij,njk->nik", dxd_dxu, dxu_dXc)
    J_X = duv_dXc @ R
    J_pose = np.concatenate([-J_X @ skew(X), duv_dXc @ R], axis=2)
    J_intr = np.zeros((n, 2, 4))
    J_intr[:, :, 0] = xd
    J_intr[:, 0, 1] = 1.0
    J_intr[:, 1, 2] = 1.0
    J_intr[:, :, 3] = f * xu * ds_dk[:, None]
    return uv, (J_pose, J_intr, J_X)


def robust_weights(r: Array, loss: str, scale: float) -> Array:
    """IRLS weights rho'(s)/s of residual vectors r [N x 2] (in sigmas), for diagnostics."""
    e = np.linalg.norm(r, axis=1)
    if loss == "huber":
        return np.where(e <= scale, 1.0, scale / np.maximum(e, 1e-12))
    if loss == "cauchy":
        return 1.0 / (1.0 + (e / scale) ** 2)
    if loss in ("none", "l2"):
        return np.ones(len(e))
    raise ValueError(f"unknown robust loss {loss!r} (huber, cauchy, none)")


@dataclass(frozen=True)
class Robust:
    sigma_px: float = 1.0
    loss: str = "huber"
    scale: float = 2.0  # in sigmas


def robustify(res: Array, rob: Robust) -> tuple[Array, Array]:
    """Square-root robust residuals: e_i = g(|r_i|) r_i / |r_i| with g = sqrt(2 rho), so that
    0.5 |e_i|^2 = rho(|r_i|) exactly, r = res / sigma. res [N x 2] pixels.

    Returns e [N x 2] and M [N x 2 x 2] = de/dres, so a factor's Jacobian is M @ J(res) and
    Gauss-Newton minimises the true robust cost (no IRLS weight lag, no cost mismatch).
    """
    r = res / rob.sigma_px
    s = np.linalg.norm(r, axis=1)
    eye = np.eye(2)[None]
    if rob.loss in ("none", "l2"):
        return r, np.broadcast_to(eye / rob.sigma_px, (len(r), 2, 2))
    k = rob.scale
    if rob.loss == "huber":
        out = s > k
        g = np.where(out, np.sqrt(np.maximum(2 * k * s - k * k, 0.0)), s)
        dg = np.where(out, k / np.maximum(g, 1e-12), 1.0)
    elif rob.loss == "cauchy":
        rho = 0.5 * k * k * np.log1p((s / k) ** 2)
        small = s < 1e-6 * k
        g = np.where(small, s, np.sqrt(2 * rho))
        dg = np.where(small, 1.0, (s / (1 + (s / k) ** 2)) / np.maximum(g, 1e-300))
    else:
        raise ValueError(f"unknown robust loss {rob.loss!r} (huber, cauchy, none)")
    pos = s > 1e-12
    ratio = np.where(pos, g / np.where(pos, s, 1.0), 1.0)
    rhat = np.where(pos[:, None], r / np.where(pos, s, 1.0)[:, None], 0.0)
    P = rhat[:, :, None] * rhat[:, None, :]
    M = (dg[:, None, None] * P + ratio[:, None, None] * (eye - P)) / rob.sigma_px
    return r * ratio[:, None], M


# ---------------------------------------------------------------- static reprojection
def _static_error(cams: list[int], obs: Array, rob: Robust, this, values, H):
    """Error of a chunk of P points seen by the same C cameras.

    Keys: pose_0, intr_0, ..., pose_{C-1}, intr_{C-1}, point_0 .. point_{P-1}.
    obs [C x P x 2] distorted pixels. Error [C * P * 2] ordered camera, point, (u, v).
    """
    keys = this.keys()
    C, P = obs.shape[:2]
    X = np.array([values.atPoint3(keys[2 * C + p]) for p in range(P)]).reshape(P, 3)
    err = np.zeros((C, P, 2))
    if H is not None:
        JX = np.zeros((P, C, P, 2, 3))
    for c in range(C):
        T = values.atPose3(keys[2 * c])
        R, t = T.rotation().matrix(), T.translation()
        intr = values.atVector(keys[2 * c + 1])
        if H is None:
            uv = project(R, t, intr, X)
        else:
            uv, (Jp, Ji, Jx) = project(R, t, intr, X, jac=True)
        e, M = robustify(uv - obs[c], rob)
        err[c] = e
        if H is not None:
            Hp = np.zeros((C, P, 2, 6))
            Hp[c] = M @ Jp
            Hi = np.zeros((C, P, 2, 4))
            Hi[c] = M @ Ji
            H[2 * c] = Hp.reshape(-1, 6)
            H[2 * c + 1] = Hi.reshape(-1, 4)
            JX[np.arange(P), c, np.arange(P)] = M @ Jx
    if H is not None:
        for p in range(P):
            H[2 * C + p] = JX[p].reshape(-1, 3)
    return err.ravel()


def _static_batched(batch, rows: tuple[int, int], cams, obs, rob, this, values, H):
    if batch.ready(values, H):
        return batch.static_slice(rows[0], rows[1], H)
    return _static_error(cams, obs, rob, this, values, H)


def static_factor(cams: list[int], point_ids: list[int], obs: Array, rob: Robust, batch=None,
                  rows: tuple[int, int] | None = None) -> gtsam.CustomFactor:
    """One factor for points `point_ids` (P) all observed in cameras `cams` (C); obs [C x P x 2].

    With `batch` (a `webcam3d.recon.batch.Batch`; one point only) the factor reads its
    residual and Jacobians from the batch's static rows a .. b-1 (its C views, in `cams`
    order) when the batch was evaluated at the Values being linearised, and computes them
    itself otherwise."""
    obs = np.asarray(obs, float)
    if obs.shape != (len(cams), len(point_ids), 2):
        raise ValueError(f"static_factor: obs shape {obs.shape} != {(len(cams), len(point_ids), 2)}")
    keys = [k for c in cams for k in (pose_key(c), intr_key(c))] + [point_key(p) for p in point_ids]
    noise = gtsam.noiseModel.Unit.Create(obs.size)
    if batch is not None:
        if obs.shape[1] != 1 or rows is None or rows[1] - rows[0] != len(cams):
            raise ValueError("static_factor: a batched factor holds one point and its C batch rows")
        return gtsam.CustomFactor(noise, keys, partial(_static_batched, batch, tuple(rows), list(cams), obs, rob))
    return gtsam.CustomFactor(noise, keys, partial(_static_error, list(cams), obs, rob))


# ---------------------------------------------------------------- spline reprojection
@dataclass(frozen=True)
class SplineSegment:
    """Observations of one spline in one camera, covering control points first .. first+m-1."""

    cam: int
    spline: int
    first: int  # first control point index in this factor
    m: int  # number of control points in this factor
    t0: float  # spline start time
    h: float  # knot spacing
    n: int  # number of control points of the whole spline
    frames: Array  # [N] frame indices (float)
    obs: Array  # [N x 2] distorted pixels
    sync: tuple[float, float] | None  # fixed (alpha, beta), or None when sync is a variable
    camera: tuple[Array, Array, Array] | None = None  # fixed (R, t, intr): no pose/intr keys


def _spline_times(seg: SplineSegment, alpha: float, beta: float) -> Array:
    t = alpha * seg.frames + beta
    # keep inside the part of the spline this factor holds
    lo = seg.t0 + seg.first * seg.h
    hi = seg.t0 + (seg.first + seg.m - 3) * seg.h
    return np.clip(t, lo, hi - 1e-9 * seg.h)


def _spline_error(seg: SplineSegment, rob: Robust, this, values, H):
    """Keys: [pose, intr,] [sync,] ctrl first .. first+m-1. Error [N * 2]."""
    keys = this.keys()
    if seg.camera is None:
        T = values.atPose3(keys[0])
        R, tr = T.rotation().matrix(), T.translation()
        intr = values.atVector(keys[1])
        off = 2
    else:
        R, tr, intr = seg.camera
        off = 0
    if seg.sync is None:
        alpha, beta = values.atVector(keys[off])
        off += 1
    else:
        alpha, beta = seg.sync
    ctrl = np.array([values.atPoint3(keys[off + i]) for i in range(seg.m)]).reshape(seg.m, 3)
    t = _spline_times(seg, alpha, beta)
    idx, B, dB = basis(t, seg.t0, seg.h, seg.n)
    loc = idx - seg.first
    X = np.einsum("nk,nkd->nd", B, ctrl[loc])
    if H is None:
        uv = project(R, tr, intr, X)
    else:
        uv, (Jp, Ji, Jx) = project(R, tr, intr, X, jac=True)
    err, M = robustify(uv - seg.obs, rob)
    if H is not None:
        Jx = M @ Jx
        if seg.camera is None:
            H[0] = (M @ Jp).reshape(-1, 6)
            H[1] = (M @ Ji).reshape(-1, 4)
        if seg.sync is None:
            V = np.einsum("nk,nkd->nd", dB, ctrl[loc])  # dX/dt
            dt = np.einsum("nij,nj->ni", Jx, V)  # [N x 2]
            Js = np.stack([dt * seg.frames[:, None], dt], axis=2)
            # clamped times do not move
            lo = seg.t0 + seg.first * seg.h
            hi = seg.t0 + (seg.first + seg.m - 3) * seg.h
            traw = alpha * seg.frames + beta
            Js[(traw < lo) | (traw > hi - 1e-9 * seg.h)] = 0.0
            H[off - 1] = Js.reshape(-1, 2)
        N = len(t)
        W = np.zeros((N, seg.m))
        W[np.arange(N)[:, None], loc] = B  # basis weight of each local control point
        Hc = np.ascontiguousarray((W.T[:, :, None, None] * Jx[None]).reshape(seg.m, 2 * N, 3))
        for i in range(seg.m):
            H[off + i] = Hc[i]
    return err.ravel()


def _spline_batched(batch, rows: tuple[int, int], seg: SplineSegment, rob: Robust, this, values, H):
    if batch.ready(values, H):
        return batch.spline_slice(rows[0], rows[1], seg.m, seg.camera is None, seg.sync is None, H)
    return _spline_error(seg, rob, this, values, H)


def spline_factor(seg: SplineSegment, rob: Robust, batch=None, rows: tuple[int, int] | None = None) -> gtsam.CustomFactor:
    """Spline reprojection of seg's observations. With `batch`, rows (a, b) of its spline rows
    are this factor's observations (see static_factor)."""
    keys = [pose_key(seg.cam), intr_key(seg.cam)] if seg.camera is None else []
    if seg.sync is None:
        keys.append(sync_key(seg.cam))
    keys += [ctrl_key(seg.spline, seg.first + i) for i in range(seg.m)]
    noise = gtsam.noiseModel.Unit.Create(2 * len(seg.frames))
    if batch is not None:
        if rows is None or rows[1] - rows[0] != len(seg.frames):
            raise ValueError("spline_factor: a batched factor needs its rows (a, b) with b - a observations")
        return gtsam.CustomFactor(noise, keys, partial(_spline_batched, batch, rows, seg, rob))
    return gtsam.CustomFactor(noise, keys, partial(_spline_error, seg, rob))


# ---------------------------------------------------------------- priors
def _motion_error(weight: float, m: int, J: list[Array], this, values, H):
    """Second differences of m consecutive control points, times weight. Error [(m-2) * 3].
    J: the constant Jacobians, one [(m-2) * 3 x 3] block per control point."""
    keys = this.keys()
    c = np.array([values.atPoint3(k) for k in keys]).reshape(m, 3)
    d = (c[:-2] - 2 * c[1:-1] + c[2:]) * weight
    if H is not None:
        for i in range(m):
            H[i] = J[i]
    return d.ravel()


def motion_prior_factor(spline: int, first: int, m: int, weight: float) -> gtsam.CustomFactor:
    """Second-difference prior on control points first .. first+m-1 (weight = 1 / sigma, 1/m)."""
    keys = [ctrl_key(spline, first + i) for i in range(m)]
    J = []
    for i in range(m):
        Ji = np.zeros((m - 2, 3, 3))
        for r, coef in ((i, 1.0), (i - 1, -2.0), (i - 2, 1.0)):
            if 0 <= r < m - 2:
                Ji[r] = coef * weight * np.eye(3)
        J.append(Ji.reshape(-1, 3))
    return gtsam.CustomFactor(gtsam.noiseModel.Unit.Create(3 * (m - 2)), keys, partial(_motion_error, weight, m, J))


def linear_motion_prior_factor(spline: int, first: int, m: int, weight: float) -> gtsam.LinearContainerFactor:
    """The motion prior of `motion_prior_factor` as a built-in GTSAM factor: the prior is
    linear in the control points (Point3, additive retraction), so a `LinearContainerFactor`
    holding its Jacobian at the origin gives the same error and linearisation at any Values,
    computed in C++ (no Python callback per linearisation or error evaluation). Built once per
    (m, weight) and re-keyed."""
    keys = gtsam.KeyVector([ctrl_key(spline, first + i) for i in range(m)])
    lin, zero = _motion_template(m, weight)[0]
    # rekey changes the keys of the container's Gaussian factor in place: give it its own copy
    return gtsam.LinearContainerFactor(lin.clone(), zero).rekey(keys)


def motion_prior_matrix(m: int, weight: float) -> Array:
    """Whitened Jacobian A [(m-2) * 3 x 3m] of the motion prior on m control points: e = A x."""
    return _motion_template(m, weight)[1]


def _motion_template(m: int, weight: float) -> tuple:
    return _motion_template_cached(int(m), float(weight))


@lru_cache(maxsize=256)
def _motion_template_cached(m: int, weight: float) -> tuple:
    """((linearised motion prior of m control points at the origin, its zero Values), its
    Jacobian A): the same for every spline of that length and weight, re-keyed by the caller."""
    fac = motion_prior_factor(0, 0, m, weight)
    zero = gtsam.Values()
    for k in fac.keys():
        zero.insert(k, np.zeros(3))
    lin = fac.linearize(zero)
    return (lin, zero), lin.jacobian()[0]


def _scale_error(d0: float, origin: Array, sigma: float, this, values, H):
    """Distance of camera centre from `origin` minus d0, over sigma. Error [1]."""
    T = values.atPose3(this.keys()[0])
    R, t = T.rotation().matrix(), T.translation()
    C = -R.T @ t
    v = C - origin
    d = np.linalg.norm(v)
    if H is not None:
        # T * Exp([omega, v]): C' = C + [C]x omega - v (first order)
        dC = np.hstack([skew(C), -np.eye(3)])
        H[0] = (v / max(d, 1e-12) @ dC / sigma).reshape(1, 6)
    return np.array([(d - d0) / sigma])


def scale_factor(cam: int, origin: Array, d0: float, sigma: float) -> gtsam.CustomFactor:
    """Gauge: fixes the distance of camera `cam`'s centre from `origin` to d0."""
    return gtsam.CustomFactor(gtsam.noiseModel.Unit.Create(1), [pose_key(cam)],
                              partial(_scale_error, float(d0), np.asarray(origin, float), float(sigma)))
