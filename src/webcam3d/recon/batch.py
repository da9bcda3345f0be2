"""Batched linearisation of all reprojection factors of one graph.

GTSAM linearises a graph factor by factor, calling each `CustomFactor`'s Python error
function. Small factors keep the graph's true sparsity (one static observation: pose,
intrinsics, point; one knot span of a spline in one camera: pose, intrinsics, sync and the
few control points of that span), but thousands of small numpy calls are slow. `Batch`
computes every residual and Jacobian of those factors in a few vectorised numpy passes for
one `gtsam.Values`; each factor's callback then only copies its slice. The batch is used only
for the Values object it was evaluated on (`values is batch.values`); any other Values (a
test, GTSAM internals) takes the factor's own direct path, which computes the same numbers.

Frames and conventions are those of `webcam3d.recon.factors`: residuals in sigmas after the
square-root robust loss, Pose3 tangent [omega, v], intrinsics [f, cx, cy, k], sync
[alpha, beta] with t = alpha * frame + beta.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gtsam
import numpy as np

from webcam3d.recon import factors as F

Array = np.ndarray


@dataclass
class StaticRows:
    """One row per static observation: camera, point key, distorted pixels; rows sorted by
    point then camera, one factor per point (its V rows a .. a+V-1, `view` = row - a)."""

    cam: Array  # [M] int
    point_key: Array  # [M] int (GTSAM keys)
    uv: Array  # [M x 2]
    view: Array  # [M] int, index of the row within its point's factor


@dataclass
class SplineRows:
    """Rows of spline observations, grouped by factor (rows a_f .. b_f of factor f).

    win_first/win_m: the control-point window of the row's factor (indices within its spline);
    ctrl_off: offset of the row's spline in the concatenated control-point list `ctrl_keys`.
    """

    cam: Array  # [N] int
    frame: Array  # [N] float
    uv: Array  # [N x 2]
    t0: Array  # [N] spline start time
    h: Array  # [N] knot spacing
    n: Array  # [N] control points of the spline
    win_first: Array  # [N]
    win_m: Array  # [N]
    ctrl_off: Array  # [N]
    ctrl_keys: list[int]
    sync_var: dict[int, bool]  # camera -> sync is a variable
    fixed_sync: dict[int, tuple[float, float]]
    fixed_cam: dict[int, tuple[Array, Array, Array]] = field(default_factory=dict)  # camera -> (R, t, intr)
    m_max: int = 6


class Batch:
    """Residuals [rows x 2] and Jacobians of all static and spline rows at one Values."""

    def __init__(self, rob: F.Robust, static: StaticRows | None = None, spline: SplineRows | None = None):
        self.rob = rob
        self.static = static
        self.spline = spline
        self.values: gtsam.Values | None = None
        self.has_jac = False
        self.diag: dict[int, Array] = {}
        self._dmax = 0.0
        self.evaluations = 0

    # ------------------------------------------------------------ evaluation
    def evaluate(self, values: gtsam.Values, jac: bool) -> None:
        """Compute every row at `values` (with Jacobians if jac) and arm the batch for it."""
        self.values, self.has_jac, self.diag, self._dmax = None, False, {}, 0.0
        self.evaluations += 1
        if self.static is not None and len(self.static.cam):
            self._static(values, jac)
        if self.spline is not None and len(self.spline.cam):
            self._spline(values, jac)
        self.values, self.has_jac = values, jac

    def error(self) -> float:
        """0.5 * sum of squared (robust, whitened) residuals at the armed Values."""
        e = 0.0
        if self.static is not None and len(self.static.cam):
            e += 0.5 * float(np.sum(self.s_err**2))
        if self.spline is not None and len(self.spline.cam):
            e += 0.5 * float(np.sum(self.d_err**2))
        return e

    @property
    def diag_max(self) -> float:
        return self._dmax

    def ready(self, values, H) -> bool:
        return values is self.values and (H is None or self.has_jac)

    def _add_diag(self, key: int, d: Array) -> None:
        self.diag[key] = self.diag.get(key, 0.0) + d

    def _add_diag_many(self, keys: list[int], D: Array) -> None:
        """Add rows of D [K x dim] to the diagonals of keys (distinct keys)."""
        if len(D):
            self._dmax = max(self._dmax, float(D.max()))
        diag = self.diag
        for k, d in zip(keys, D):
            old = diag.get(k)
            diag[k] = d if old is None else old + d

    def _static(self, values, jac: bool) -> None:
        S = self.static
        keys, inv = np.unique(S.point_key, return_inverse=True)
        X = _point3_rows(values, keys)[inv]
        M = len(S.cam)
        self.s_err, (Hp, Hi, Hx) = _project_whitened(S.cam, X, S.uv, lambda c: _camera(values, c), self.rob, jac)
        if not jac:
            return
        self.s_Hx, self.s_Jp, self.s_Ji = Hx, Hp, Hi
        self._s_placed = None  # factor-slice layout, built when a factor asks (GTSAM linearisation)
        self._add_camera_diag(S.cam, {F.pose_key: Hp, F.intr_key: Hi})
        q = Hx[:, 0] ** 2 + Hx[:, 1] ** 2
        dp = np.stack([np.bincount(inv, weights=q[:, d], minlength=len(keys)) for d in range(3)], 1)
        self._add_diag_many(keys.tolist(), dp)

    def _add_camera_diag(self, cam: Array, blocks: dict, skip: set = frozenset()) -> None:
        """Add the squared column norms of the row blocks {key function: H [N x 2 x d]} of each
        camera's rows to the diagonal of that camera's variable (cameras in skip left out)."""
        cams = [c for c in np.unique(cam).tolist() if c not in skip]
        if not cams:
            return
        onehot = (cam[None, :] == np.array(cams)[:, None]).astype(float)
        for key, H in blocks.items():
            D = onehot @ np.einsum("nij,nij->nj", H, H)
            for c, d in zip(cams, D):
                self._add_diag(key(int(c)), d)

    def _spline(self, values, jac: bool) -> None:
        S = self.spline
        N = len(S.cam)
        ctrl = _point3_rows(values, S.ctrl_keys)
        alpha, beta = np.zeros(N), np.zeros(N)
        cams = np.unique(S.cam)
        for c in cams:
            m = S.cam == c
            a, b = values.atVector(F.sync_key(int(c))) if S.sync_var[int(c)] else S.fixed_sync[int(c)]
            alpha[m], beta[m] = a, b
        traw = alpha * S.frame + beta
        lo = S.t0 + S.win_first * S.h
        hi = S.t0 + (S.win_first + S.win_m - 3) * S.h - 1e-9 * S.h
        t = np.clip(traw, lo, hi)
        clamped = (traw < lo) | (traw > hi)
        u = (t - S.t0) / S.h
        seg = np.clip(np.floor(u).astype(np.int64), 0, S.n - 4)
        s = u - seg
        s2, s3 = s * s, s * s * s
        B = np.stack([(1 - s) ** 3, 3 * s3 - 6 * s2 + 4, -3 * s3 + 3 * s2 + 3 * s + 1, s3], axis=1) / 6.0
        gidx = S.ctrl_off[:, None] + seg[:, None] + np.arange(4)[None]
        P = ctrl[gidx]  # [N x 4 x 3]
        X = np.einsum("nk,nkd->nd", B, P)
        self.d_err, (Hp, Hi, Jx) = _project_whitened(
            S.cam, X, S.uv, lambda c: S.fixed_cam[c] if c in S.fixed_cam else _camera(values, c), self.rob, jac)
        if not jac:
            return
        self.d_Hp, self.d_Hi = Hp.reshape(2 * N, 6), Hi.reshape(2 * N, 4)
        self.d_Hx, self.d_B, self.d_seg = Jx, B, seg  # for webcam3d.recon.solve
        dB = np.stack([-3 * (1 - s) ** 2, 9 * s2 - 12 * s, -9 * s2 + 6 * s + 3, 3 * s2], axis=1) / (6.0 * S.h[:, None])
        V = np.einsum("nk,nkd->nd", dB, P)
        dt = np.einsum("nij,nj->ni", Jx, V)
        dt[clamped] = 0.0
        Hs = np.stack([dt * S.frame[:, None], dt], axis=2)
        self.d_Hs = Hs.reshape(2 * N, 2)
        # damping diagonal of the control points: each row touches its 4 basis control points
        nctrl = len(S.ctrl_keys)
        dc = np.zeros((nctrl, 3))
        for k in range(4):
            Hk = B[:, k, None, None] * Jx
            q = Hk[:, 0] ** 2 + Hk[:, 1] ** 2
            gi = S.ctrl_off + seg + k
            for d in range(3):
                dc[:, d] += np.bincount(gi, weights=q[:, d], minlength=nctrl)
        self._d_Hc = None  # factor-slice layout, built when a factor asks (GTSAM linearisation)
        self._add_camera_diag(S.cam, {F.pose_key: Hp, F.intr_key: Hi}, skip=set(S.fixed_cam))
        self._add_camera_diag(S.cam, {F.sync_key: Hs}, skip={c for c, var in S.sync_var.items() if not var})
        self._add_diag_many(S.ctrl_keys, dc)

    # ------------------------------------------------------------ factor slices
    def _static_placed(self) -> tuple[Array, Array]:
        """Pose / intrinsics blocks of each static row placed at its view in its factor's 2V
        rows: ([M x 2V x 6], [M x 2V x 4])."""
        if self._s_placed is None:
            S = self.static
            M = len(S.cam)
            V = int(S.view.max()) + 1
            r = np.arange(M)
            Hp, Hi = np.zeros((M, 2 * V, 6)), np.zeros((M, 2 * V, 4))
            for i in range(2):
                Hp[r, 2 * S.view + i] = self.s_Jp[:, i]
                Hi[r, 2 * S.view + i] = self.s_Ji[:, i]
            self._s_placed = (Hp, Hi)
        return self._s_placed

    @property
    def d_Hc(self) -> Array:
        """Control-point blocks by window slot [m_max x 2N x 3] (contiguous factor slices): row
        n touches its 4 basis control points, at slots seg - win_first + k."""
        if self._d_Hc is None:
            S = self.spline
            N = len(S.cam)
            Hc = np.zeros((S.m_max, N, 2, 3))
            r = np.arange(N)
            loc = self.d_seg - S.win_first
            for k in range(4):
                Hc[loc + k, r] = self.d_B[:, k, None, None] * self.d_Hx
            self._d_Hc = Hc.reshape(S.m_max, 2 * N, 3)
        return self._d_Hc

    def static_slice(self, a: int, b: int, H) -> Array:
        if H is not None:
            n = 2 * (b - a)
            s_Hp, s_Hi = self._static_placed()
            for v in range(b - a):
                H[2 * v] = s_Hp[a + v, :n]
                H[2 * v + 1] = s_Hi[a + v, :n]
            H[b - a << 1] = self.s_Hx[a:b].reshape(n, 3)
        return self.s_err[a:b].ravel()

    def spline_slice(self, a: int, b: int, m: int, has_cam: bool, has_sync: bool, H) -> Array:
        if H is not None:
            off = 0
            if has_cam:
                H[0] = self.d_Hp[2 * a:2 * b]
                H[1] = self.d_Hi[2 * a:2 * b]
                off = 2
            if has_sync:
                H[off] = self.d_Hs[2 * a:2 * b]
                off += 1
            Hc = self.d_Hc
            a2, b2 = 2 * a, 2 * b
            for j in range(m):
                H[off + j] = Hc[j, a2:b2]
        return self.d_err[a:b].ravel()


def _point3_rows(values, keys: Array) -> Array:
    """Point3 values of `keys` [K] as [K x 3], read in one call instead of K Python calls.

    gtsam.utilities.extractPoint3 lists every Point3 of `values` in key order (GTSAM 4.3 also
    appends unfilled rows for the other vector-valued variables, hence the first rows only);
    spot-checked against atPoint3, with the per-key read as the fallback."""
    keys = np.asarray(keys).astype(np.uint64)
    every = np.asarray(values.keys(), dtype=np.uint64)
    every = every[np.isin(every >> np.uint64(56), _POINT3_CHARS)]
    if len(keys) and len(every):
        P = gtsam.utilities.extractPoint3(values)
        idx = np.searchsorted(every, keys).clip(0, len(every) - 1)
        if len(P) >= len(every) and np.array_equal(every[idx], keys):
            P = P[: len(every)]
            probe = np.unique([0, len(every) // 2, len(every) - 1])
            if all(np.array_equal(P[i], values.atPoint3(int(every[i]))) for i in probe):
                return P[idx]
    return np.array([values.atPoint3(int(k)) for k in keys]).reshape(-1, 3)


_POINT3_CHARS = np.array([ord("c"), ord("p")], np.uint64)  # symbols of the Point3 variables (factors.ctrl_key, point_key)


def _camera(values, c: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R, t, intrinsics) of camera c in `values`."""
    T = values.atPose3(F.pose_key(c))
    return T.rotation().matrix(), T.translation(), values.atVector(F.intr_key(c))


def _whitened_jacobians(R: Array, t: Array, intr: Array, X: Array, W: Array) -> tuple[Array, Array, Array]:
    """Jacobians of the whitened robust residual W (uv - obs) of points X [N x 3] seen by
    cam_from_world (R, t) with intrinsics [f, cx, cy, k]: (H_pose [N x 2 x 6], H_intr
    [N x 2 x 4], H_point [N x 2 x 3]), i.e. W @ J of `factors.project`'s J_pose, J_intr, J_X,
    written out elementwise (no stacked 3x3 products)."""
    f, cx, cy, k = intr
    Xc = X @ R.T + t
    z = np.maximum(Xc[:, 2], 1e-6)
    iz = 1.0 / z
    x, y = Xc[:, 0] * iz, Xc[:, 1] * iz
    ru2 = x * x + y * y
    D = np.sqrt(np.maximum(1.0 - 4.0 * k * ru2, 1e-12))
    s = 2.0 / (1.0 + D)
    q = 1.0 / (D * (1.0 + D) ** 2)
    ds_dru2, ds_dk = 4.0 * k * q, 4.0 * ru2 * q
    a00, a01, a11 = s + 2.0 * ds_dru2 * x * x, 2.0 * ds_dru2 * x * y, s + 2.0 * ds_dru2 * y * y
    fz = f * iz
    # d uv / d Xc (2 x 3): f / z * [[a00, a01, -(a00 x + a01 y)], [a01, a11, -(a01 x + a11 y)]]
    d0 = np.stack([a00, a01, -(a00 * x + a01 * y)], 1) * fz[:, None]
    d1 = np.stack([a01, a11, -(a01 * x + a11 * y)], 1) * fz[:, None]
    w00, w01, w10, w11 = W[:, 0, 0, None], W[:, 0, 1, None], W[:, 1, 0, None], W[:, 1, 1, None]
    G = np.stack([w00 * d0 + w01 * d1, w10 * d0 + w11 * d1], 1)  # W @ d uv / d Xc
    Hx = (G.reshape(-1, 3) @ R).reshape(-1, 2, 3)
    Hp = np.concatenate([np.cross(X[:, None, :], Hx), Hx], axis=2)  # -Hx [X]x (row-wise X x h), Hx
    Hi = np.empty((len(X), 2, 4))
    xd0, xd1 = x * s, y * s
    g0, g1 = f * x * ds_dk, f * y * ds_dk
    Hi[:, 0, 0], Hi[:, 1, 0] = W[:, 0, 0] * xd0 + W[:, 0, 1] * xd1, W[:, 1, 0] * xd0 + W[:, 1, 1] * xd1
    Hi[:, :, 1], Hi[:, :, 2] = W[:, :, 0], W[:, :, 1]
    Hi[:, 0, 3], Hi[:, 1, 3] = W[:, 0, 0] * g0 + W[:, 0, 1] * g1, W[:, 1, 0] * g0 + W[:, 1, 1] * g1
    return Hp, Hi, Hx


def _project_whitened(cam: Array, X: Array, uv_obs: Array, camera, rob: F.Robust, jac: bool):
    """Whitened robust residuals e [M x 2] of points X [M x 3] seen by cameras cam [M] at
    uv_obs (camera(c) -> (R, t, intr)), and with jac their Jacobians (H_pose [M x 2 x 6],
    H_intr [M x 2 x 4], H_point [M x 2 x 3]) = (de/dres) @ J, else (None, None, None).
    The residuals are those of `factors.project` (same arithmetic)."""
    M = len(cam)
    res = np.zeros((M, 2))
    groups = []
    for c in np.unique(cam):
        m = np.flatnonzero(cam == c)
        R, t, intr = camera(int(c))
        res[m] = F.project(R, t, intr, X[m]) - uv_obs[m]
        groups.append((m, R, t, intr))
    e, W = F.robustify(res, rob)
    if not jac:
        return e, (None, None, None)
    H = (np.empty((M, 2, 6)), np.empty((M, 2, 4)), np.empty((M, 2, 3)))
    for m, R, t, intr in groups:
        for dst, src in zip(H, _whitened_jacobians(R, t, intr, X[m], W[m])):
            dst[m] = src
    return e, H
