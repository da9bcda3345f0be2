"""Sparse normal equations of one bundle-adjustment graph, assembled in numpy from its batch.

`webcam3d.recon.lm.levenberg_marquardt` needs, per iteration, the Gauss-Newton system of the
whole graph at the current Values and its solution for a few damping values. Linearising the
graph with GTSAM calls one Python callback per reprojection factor and GTSAM's elimination
then rebuilds each factor's Hessian; both dominate a BA here. `NormalEquations` builds the
same system H = J^T J, g = J^T e directly from the Jacobians the `Batch` already holds (one
vectorised pass), adds the prior factors (GTSAM linearisation of the few camera priors; the
constant Hessian of the linear motion priors) and solves (H + damping) delta = -g by a Schur
complement on the camera-side variables: the Point3 block is banded (static points alone,
spline control points coupled at most 3 apart) and is factored by LAPACK's banded Cholesky.
The solution is that of GTSAM's elimination of the same damped system (tests compare them),
up to rounding.

Layout: camera-side variables (Pose3 'x' [omega, v], intrinsics 'k', sync 's') first, in key
order, then every Point3 variable (static points 'p', spline control points 'c') in key order,
3 columns each. A graph with other variables or factors is not supported (`supported`): the
caller keeps GTSAM's path then.
"""

from __future__ import annotations

import gtsam
import numpy as np
import scipy.linalg
import scipy.sparse as sp

from webcam3d.recon import factors as F
from webcam3d.recon.batch import _POINT3_CHARS, _point3_rows

Array = np.ndarray
_CAM_CHARS = {ord("x"): 6, ord("s"): 2}  # intrinsics 'k': dimension read from the Values


BAND = 11  # scalar half-bandwidth of the Point3 block: control points up to 3 apart, 3 columns each


def _band_matvec(ab: Array, x: Array) -> Array:
    """H @ x for symmetric H in upper band storage ab [BAND + 1 x n]."""
    u = ab.shape[0] - 1
    y = ab[u] * x
    for k in range(1, u + 1):
        y[:-k] += ab[u - k, k:] * x[k:]
        y[k:] += ab[u - k, k:] * x[:-k]
    return y


def _gram(A: Array, B: Array) -> Array:
    """Per row n: A_n^T B_n for A [n x 2 x p], B [n x 2 x q] -> [n x p x q] (broadcast products
    for the small 3 x 3 case, numpy's batched matmul, faster for wider A, otherwise)."""
    if A.shape[2] > 3:
        return np.matmul(A.transpose(0, 2, 1), B)
    return A[:, 0, :, None] * B[:, 0, None, :] + A[:, 1, :, None] * B[:, 1, None, :]


def _jte(A: Array, e: Array) -> Array:
    """Per row n: A_n^T e_n for A [n x 2 x p], e [n x 2] -> [n x p]."""
    return A[:, 0] * e[:, :1] + A[:, 1] * e[:, 1:]


def _rowsum(pos: Array, w: Array | None, vals: Array, size: int) -> Array:
    """out[i] = sum over rows n and slots k with pos[n, k] = i of w[n, k] * vals[n]
    (pos [n] or [n x K], w like pos or None for ones, vals [n x d]) -> [size x d]."""
    pos = np.asarray(pos).reshape(len(vals), -1)
    K = pos.shape[1]
    w = np.ones(pos.shape) if w is None else np.asarray(w).reshape(pos.shape)
    sel = sp.csr_matrix((w.ravel(), (pos.ravel(), np.repeat(np.arange(len(vals)), K))), shape=(size, len(vals)))
    return np.asarray(sel @ vals.reshape(len(vals), -1))


class NormalEquations:
    """Gauss-Newton system of `G` (a webcam3d.recon.graph.Graph) over the keys of `values`."""

    def __init__(self, G, values: gtsam.Values):
        self.G = G
        keys = np.asarray(values.keys(), dtype=np.uint64)
        ch = (keys >> np.uint64(56)).astype(int)
        self.supported = bool(np.isin(ch, list(_CAM_CHARS) + [ord("k")] + [int(c) for c in _POINT3_CHARS]).all())
        cam = keys[~np.isin(ch, _POINT3_CHARS)]
        self.point_keys = keys[np.isin(ch, _POINT3_CHARS)]
        self.cam_keys = [int(k) for k in cam]
        dims = [_CAM_CHARS.get(int(k) >> 56) or len(values.atVector(int(k))) for k in self.cam_keys]
        self.cam_dim = dict(zip(self.cam_keys, dims))
        off = np.r_[0, np.cumsum(dims)].astype(int)
        self.cam_off = dict(zip(self.cam_keys, off[:-1].tolist()))
        self.nc = int(off[-1])
        self.ns = len(self.point_keys)
        self.n = self.nc + 3 * self.ns
        self.key_cols = [(k, self.cam_off[k], self.cam_dim[k]) for k in self.cam_keys] + \
            [(int(k), self.nc + 3 * i, 3) for i, k in enumerate(self.point_keys)]
        b = G.batch
        if b.static is not None and len(b.static.cam):
            self.s_pos = np.searchsorted(self.point_keys, b.static.point_key.astype(np.uint64))
        if b.spline is not None and len(b.spline.cam):
            self.c_pos = np.searchsorted(self.point_keys, np.asarray(b.spline.ctrl_keys, dtype=np.uint64))
            self.supported &= bool(np.all(self.point_keys[self.c_pos.clip(0, max(self.ns - 1, 0))] ==
                                          np.asarray(b.spline.ctrl_keys, np.uint64)))
            # a spline's control points must be consecutive Point3 columns (base + k addresses them)
            for off, n in {(int(o), int(n)) for o, n in zip(b.spline.ctrl_off, b.spline.n)}:
                self.supported &= bool(np.array_equal(self.c_pos[off:off + n], self.c_pos[off] + np.arange(n)))
        self.motion_band = self._motion_band() if self.G.motion else None
        if self.G.motion and self.motion_band is None:  # a prior couples columns outside the band: GTSAM path
            self.supported = False

    # ------------------------------------------------------------ constant parts
    def _motion_band(self) -> Array | None:
        """Hessian A^T A of the linear motion priors over the Point3 columns, in the upper band
        storage of `_band` (second differences couple control points at most 2 apart); None
        when a prior couples columns farther apart than the band holds."""
        ab = np.zeros((BAND + 1, 3 * self.ns))
        for keys, A in self.G.motion:
            pos = np.searchsorted(self.point_keys, np.asarray(keys, np.uint64))
            idx = (3 * pos[:, None] + np.arange(3)[None]).ravel()
            Hm = A.T @ A  # [3m x 3m]
            i, j = np.nonzero(np.triu(Hm) != 0)
            r, c = idx[i], idx[j]
            if np.any(c - r > BAND) or np.any(c < r):
                return None
            np.add.at(ab, (BAND + r - c, c), Hm[i, j])
        return ab

    # ------------------------------------------------------------ assembly
    def assemble(self, values: gtsam.Values) -> None:
        """The undamped blocks at `values` (G.batch must hold its Jacobians there): HCC
        [nc x nc] and HCS [nc x 3 ns] dense, HSS [3 ns x 3 ns] in band storage (block diagonal
        for static points, banded for spline control points), gradient g = J^T e [n]."""
        b = self.G.batch
        if not b.ready(values, True):
            raise ValueError("NormalEquations.assemble: the batch was not evaluated with Jacobians at these values")
        nc, ns = self.nc, self.ns
        HCC = np.zeros((nc, nc))
        HCS = np.zeros((nc, ns, 3))
        gC = np.zeros(nc)
        gS = np.zeros((ns, 3))
        blocks = []  # (offset d, [ns x 9]): row i holds block (i, i + d) of HSS
        groups = []  # (camera columns, Jc [n x 2 x q], Hx [n x 2 x 3], Point3 per row [n x K], weights [n x K])
        if b.static is not None and len(b.static.cam):
            S = b.static
            M = len(S.cam)
            blocks.append((0, _rowsum(self.s_pos, None, _gram(b.s_Hx, b.s_Hx).reshape(M, 9), ns)))
            gS += _rowsum(self.s_pos, None, _jte(b.s_Hx, b.s_err), ns)
            for c in np.unique(S.cam).tolist():
                m = np.flatnonzero(S.cam == c)
                groups.append((self._cols(F.pose_key(c)) + self._cols(F.intr_key(c)),
                               np.concatenate([b.s_Jp[m], b.s_Ji[m]], axis=2), b.s_Hx[m], b.s_err[m],
                               self.s_pos[m, None], np.ones((len(m), 1))))
        if b.spline is not None and len(b.spline.cam):
            S = b.spline
            N = len(S.cam)
            Hx, e, B = b.d_Hx, b.d_err, b.d_B
            base = self.c_pos[S.ctrl_off + b.d_seg]  # columns base + k, k < 4 (checked in __init__)
            Q = _gram(Hx, Hx).reshape(N, 9)
            pos4 = base[:, None] + np.arange(4)[None]
            for d in range(4):
                w = np.stack([B[:, k] * B[:, k + d] for k in range(4 - d)], 1)
                blocks.append((d, _rowsum(pos4[:, : 4 - d], w, Q, ns)))
            gS += _rowsum(pos4, B, _jte(Hx, e), ns)
            Hp, Hi, Hs = b.d_Hp.reshape(N, 2, 6), b.d_Hi.reshape(N, 2, 4), b.d_Hs.reshape(N, 2, 2)
            for c in np.unique(S.cam).tolist():
                m = np.flatnonzero(S.cam == c)
                cols, parts = [], []
                if c not in S.fixed_cam:
                    cols += self._cols(F.pose_key(c)) + self._cols(F.intr_key(c))
                    parts += [Hp[m], Hi[m]]
                if S.sync_var.get(c, False):
                    cols += self._cols(F.sync_key(c))
                    parts.append(Hs[m])
                if parts:
                    groups.append((cols, np.concatenate(parts, axis=2), Hx[m], e[m], pos4[m], B[m]))
        for cols, Jc, Hx, e, pos, w in groups:
            L = np.asarray(cols)
            J2 = Jc.reshape(-1, len(L))
            HCC[np.ix_(L, L)] += J2.T @ J2
            gC[L] += J2.T @ e.ravel()
            W = _gram(Jc, Hx).reshape(len(Jc), -1)  # [n x 3q]
            HCS[L] += _rowsum(pos, w, W, ns).reshape(ns, len(L), 3).transpose(1, 0, 2)
        # camera priors (GTSAM linearisation: Pose3 prior, scale, intrinsics, sync, held focal)
        lin = self.G.priors.linearize(values)
        for i in range(lin.size()):
            fac = lin.at(i)
            A, bb = fac.jacobian()
            cols = np.concatenate([self._cols(int(k)) for k in fac.keys()]).astype(int)
            HCC[np.ix_(cols, cols)] += A.T @ A
            gC[cols] -= A.T @ bb
        gS = gS.ravel()
        # motion priors: e = A x (linear, zero at the origin), g = A^T A x
        self.HSS = self._band(blocks)
        if self.motion_band is not None:
            self.HSS += self.motion_band
            gS = gS + _band_matvec(self.motion_band, _point3_rows(values, self.point_keys).ravel())
        self.HCC, self.HCS, self.gC, self.gS = HCC, HCS.reshape(nc, 3 * ns), gC, gS

    def _cols(self, key: int) -> list[int]:
        o = self.cam_off[key]
        return list(range(o, o + self.cam_dim[key]))

    def _band(self, blocks) -> Array:
        """HSS [3 ns x 3 ns] in LAPACK upper band storage ab [BAND + 1 x 3 ns], ab[BAND + r - c, c]
        = H[r, c] for c >= r, from the summed blocks [(d, [ns x 9]): block (i, i + d) = row i]
        (static points: d = 0; a spline's control points k apart: d = k <= 3, hence BAND = 11)."""
        ns = self.ns
        ab = np.zeros((BAND + 1, 3 * ns))
        for d, T in blocks:
            n = ns - d
            i = np.arange(n)
            for a in range(3):
                for b in range(3):
                    if d == 0 and b < a:
                        continue
                    ab[BAND - (3 * d + b - a), 3 * (i + d) + b] += T[:n, 3 * a + b]
        return ab

    # ------------------------------------------------------------ solve
    def damping_diagonal(self, diag: dict[int, Array], lam: float, floor: float) -> Array:
        """lam * max(diag(J^T J), floor) per column (Marquardt scaling, as lm._damping)."""
        D = np.zeros(self.n)
        for k, o, d in self.key_cols:
            v = diag.get(k)
            if v is not None:
                D[o:o + d] = v
        return lam * np.maximum(D, floor)

    def solve(self, lam: float, diag: dict[int, Array], floor: float) -> tuple[gtsam.VectorValues, float]:
        """The damped step (Schur complement on the camera-side variables; the Point3 block is
        banded and factored by a banded Cholesky) and its predicted error reduction under the
        undamped quadratic model. RuntimeError where a factor is not positive definite (as
        GTSAM's elimination throws: the caller damps more)."""
        nc = self.nc
        D = self.damping_diagonal(diag, lam, floor)
        try:
            if self.ns:
                ab = self.HSS.copy()
                ab[BAND] += D[nc:]
                cb = scipy.linalg.cholesky_banded(ab, lower=False, check_finite=False)
                z = scipy.linalg.cho_solve_banded((cb, False), self.gS, check_finite=False)
            else:
                z = np.zeros(0)
            if nc:
                Y = scipy.linalg.cho_solve_banded((cb, False), np.ascontiguousarray(self.HCS.T), check_finite=False) \
                    if self.ns else np.zeros((0, nc))
                Sc = self.HCC + np.diag(D[:nc]) - self.HCS @ Y
                xc = scipy.linalg.cho_solve(scipy.linalg.cho_factor(Sc, check_finite=False), -self.gC + self.HCS @ z)
                xs = -z - Y @ xc
            else:
                xc, xs = np.zeros(0), -z
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise RuntimeError(f"sparse LM step: system not positive definite ({exc})") from exc
        x = np.r_[xc, xs]
        if not np.all(np.isfinite(x)):
            raise RuntimeError("sparse LM step: non-finite solution (indeterminant system)")
        Hx_c = self.HCC @ xc + self.HCS @ xs
        Hx_s = self.HCS.T @ xc + _band_matvec(self.HSS, xs)
        pred = -(self.gC @ xc + self.gS @ xs + 0.5 * (xc @ Hx_c + xs @ Hx_s))
        delta = gtsam.VectorValues()
        for k, o, d in self.key_cols:
            delta.insert(k, x[o:o + d])
        return delta, float(pred)

    @property
    def g(self) -> Array:
        return np.r_[self.gC, self.gS]
