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
        X = np.array([values.atPoint3(int(k)) for k in keys]).reshape(-1, 3)[inv]
        M = len(S.cam)
        res, (Jp, Ji, Jx) = _project_rows(S.cam, X, S.uv, lambda c: _camera(values, c), jac)
        e, W = F.robustify(res, self.rob)
        self.s_err = e
        if not jac:
            return
        Hp, Hi, self.s_Hx = W @ Jp, W @ Ji, W @ Jx
        # pose / intrinsics blocks placed at the row's view in its factor's 2V rows
        V = int(S.view.max()) + 1
        r = np.arange(M)
        self.s_Hp = np.zeros((M, 2 * V, 6))
        self.s_Hi = np.zeros((M, 2 * V, 4))
        for i in range(2):
            self.s_Hp[r, 2 * S.view + i] = Hp[:, i]
            self.s_Hi[r, 2 * S.view + i] = Hi[:, i]
        for c in np.unique(S.cam):
            m = S.cam == c
            self._add_diag(F.pose_key(int(c)), (Hp[m] ** 2).sum((0, 1)))
            self._add_diag(F.intr_key(int(c)), (Hi[m] ** 2).sum((0, 1)))
        dp = np.zeros((len(keys), 3))
        np.add.at(dp, inv, (self.s_Hx**2).sum(1))
        self._add_diag_many(keys.tolist(), dp)

    def _spline(self, values, jac: bool) -> None:
        S = self.spline
        N = len(S.cam)
        ctrl = np.array([values.atPoint3(k) for k in S.ctrl_keys]).reshape(-1, 3)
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
        res, (Jp, Ji, Jx) = _project_rows(
            S.cam, X, S.uv, lambda c: S.fixed_cam[c] if c in S.fixed_cam else _camera(values, c), jac)
        e, W = F.robustify(res, self.rob)
        self.d_err = e
        if not jac:
            return
        Jx = W @ Jx
        self.d_Hp, self.d_Hi = W @ Jp, W @ Ji
        dB = np.stack([-3 * (1 - s) ** 2, 9 * s2 - 12 * s, -9 * s2 + 6 * s + 3, 3 * s2], axis=1) / (6.0 * S.h[:, None])
        V = np.einsum("nk,nkd->nd", dB, P)
        dt = np.einsum("nij,nj->ni", Jx, V)
        dt[clamped] = 0.0
        self.d_Hs = np.stack([dt * S.frame[:, None], dt], axis=2)
        loc = seg[:, None] - S.win_first[:, None] + np.arange(4)[None]
        Hc = np.zeros((N, S.m_max, 2, 3))
        Hc[np.arange(N)[:, None], loc] = B[:, :, None, None] * Jx[:, None]
        self.d_Hc = np.ascontiguousarray(Hc.transpose(1, 0, 2, 3))  # [m_max x N x 2 x 3]: contiguous slices
        for c in cams:
            m = S.cam == c
            if int(c) not in S.fixed_cam:
                self._add_diag(F.pose_key(int(c)), (self.d_Hp[m] ** 2).sum((0, 1)))
                self._add_diag(F.intr_key(int(c)), (self.d_Hi[m] ** 2).sum((0, 1)))
            if S.sync_var[int(c)]:
                self._add_diag(F.sync_key(int(c)), (self.d_Hs[m] ** 2).sum((0, 1)))
        dc = np.zeros((len(S.ctrl_keys) + S.m_max, 3))
        np.add.at(dc, (S.ctrl_off + S.win_first)[:, None] + np.arange(S.m_max)[None], (Hc**2).sum(2))
        self._add_diag_many(S.ctrl_keys, dc[: len(S.ctrl_keys)])

    # ------------------------------------------------------------ factor slices
    def static_slice(self, a: int, b: int, H) -> Array:
        if H is not None:
            n = 2 * (b - a)
            for v in range(b - a):
                H[2 * v] = self.s_Hp[a + v, :n]
                H[2 * v + 1] = self.s_Hi[a + v, :n]
            H[b - a << 1] = self.s_Hx[a:b].reshape(n, 3)
        return self.s_err[a:b].ravel()

    def spline_slice(self, a: int, b: int, m: int, has_cam: bool, has_sync: bool, H) -> Array:
        if H is not None:
            off = 0
            if has_cam:
                H[0] = self.d_Hp[a:b].reshape(-1, 6)
                H[1] = self.d_Hi[a:b].reshape(-1, 4)
                off = 2
            if has_sync:
                H[off] = self.d_Hs[a:b].reshape(-1, 2)
                off += 1
            Hc = self.d_Hc
            n = 2 * (b - a)
            for j in range(m):
                H[off + j] = Hc[j, a:b].reshape(n, 3)
        return self.d_err[a:b].ravel()


def _camera(values, c: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R, t, intrinsics) of camera c in `values`."""
    T = values.atPose3(F.pose_key(c))
    return T.rotation().matrix(), T.translation(), values.atVector(F.intr_key(c))


def _project_rows(cam: np.ndarray, X: np.ndarray, uv_obs: np.ndarray, camera, jac: bool):
    """Reprojection residuals [M x 2] of points X [M x 3] seen by cameras cam [M] at uv_obs,
    camera(c) -> (R, t, intr); with jac also (J_pose [M x 2 x 6], J_intr [M x 2 x 4],
    J_point [M x 2 x 3]), else (None, None, None)."""
    M = len(cam)
    res = np.zeros((M, 2))
    J = (np.zeros((M, 2, 6)), np.zeros((M, 2, 4)), np.zeros((M, 2, 3))) if jac else (None, None, None)
    for c in np.unique(cam):
        m = cam == c
        R, t, intr = camera(int(c))
        if jac:
            uv, blocks = F.project(R, t, intr, X[m], jac=True)
            for dst, src in zip(J, blocks):
                dst[m] = src
        else:
            uv = F.project(R, t, intr, X[m])
        res[m] = uv - uv_obs[m]
    return res, J
