"""Move a reconstruction along its focal ambiguity: the metric reconstruction that projects
(almost) exactly like the given one but where camera `cam` has focal `f_new`.

All reconstructions that project alike differ by a projective transform H of 3D space. In
camera `cam`'s frame, with P_cam = K [I | 0], the member with focal f' has
H^-1 = [[A, 0], [v^T, 1]], A = K^-1 K' (principal points are kept), and every other camera
P_c H^-1 = K_c [R_c A + t_c v^T | t_c] must again be metric (zero skew, square pixels, its
principal point): v and the other focals are fitted to that by least squares. On a
near-degenerate pair (principal axes nearly coplanar) the fit is (nearly) exact for any f';
on a well-posed pair it is not, and the BA that follows raises the cost accordingly.
Distortion k (focal-normalised) is rescaled so the distortion in pixels is unchanged.
Structure (static points, spline control points) is mapped by H. The gauge scale (distance
of camera `second` from `cam`) is kept.

This gives the probe BAs of the ground-plane prior (webcam3d.recon.focal_search.plane_prior) a start
on the valley floor instead of a start they need tens of LM iterations to slide from.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

from webcam3d.camera import Pose
from webcam3d.recon.problem import State
from webcam3d.recon.spline import Spline

Array = np.ndarray


def _K(f: float, cx: float, cy: float) -> Array:
    return np.array([[f, 0, cx], [0, f, cy], [0, 0, 1.0]])


def transfer(state: State, cam: int, f_new: float, second: int, d0: float) -> tuple[State, float]:
    """The member of the focal family of `state` where camera `cam` has focal f_new.

    Returns (new state, rms of the metric-camera fit: 0 on an exactly degenerate pair)."""
    Ra, ta = state.poses[cam].R, state.poses[cam].t
    f, cx, cy, _ = state.intr[cam]
    A = np.linalg.inv(_K(f, cx, cy)) @ _K(f_new, cx, cy)
    others = [c for c in sorted(state.poses) if c != cam]
    rel = {}
    for c in others:
        R = state.poses[c].R @ Ra.T
        rel[c] = (R, state.poses[c].t - R @ ta)
    iu = np.triu_indices(3)

    def metric(p):
        v = p[:3]
        out = []
        for j, c in enumerate(others):
            fc, ccx, ccy, _ = state.intr[c]
            R, t = rel[c]
            M = _K(fc, ccx, ccy) @ (R @ A + np.outer(t, v))
            W = np.linalg.inv(_K(p[3 + j], ccx, ccy)) @ M
            G = W @ W.T
            out.append((G / (np.trace(G) / 3) - np.eye(3))[iu])
        return np.concatenate(out)

    p0 = np.r_[np.zeros(3), [state.intr[c][0] * f_new / f for c in others]]
    sol = least_squares(metric, p0, x_scale=np.r_[np.full(3, 1e-2), p0[3:]], method="lm", max_nfev=400)
    v = sol.x[:3]
    new_poses, new_intr = {cam: state.poses[cam]}, dict(state.intr)
    ia = np.array(state.intr[cam], float)
    ia[0], ia[3] = f_new, ia[3] * (f_new / f) ** 2
    new_intr[cam] = ia
    cam_rel = {}
    for j, c in enumerate(others):
        fc, ccx, ccy, kc = state.intr[c]
        fn = float(sol.x[3 + j])
        R, t = rel[c]
        Kn_inv = np.linalg.inv(_K(fn, ccx, ccy))
        W = Kn_inv @ _K(fc, ccx, ccy) @ (R @ A + np.outer(t, v))
        U, S, Vt = np.linalg.svd(W)
        Rn = U @ Vt
        lam = S.mean()
        if np.linalg.det(Rn) < 0:
            Rn, lam = -Rn, -lam
        tn = Kn_inv @ _K(fc, ccx, ccy) @ t / lam
        cam_rel[c] = (Rn, tn)
        new_intr[c] = np.array([fn, ccx, ccy, kc * (fn / fc) ** 2])
    Ainv = np.linalg.inv(A)

    def to_a(X: Array) -> Array:  # world -> new member, in cam's frame (before the scale)
        Xa = X @ Ra.T + ta
        Y = Xa @ Ainv.T
        return Y / (1.0 - Y @ v)[:, None]

    Cb = -cam_rel[second][0].T @ cam_rel[second][1]
    s = d0 / max(np.linalg.norm(Cb), 1e-12)

    def back(Y: Array) -> Array:  # new member in cam's frame, scaled -> world
        return (s * Y - ta) @ Ra

    for c, (Rn, tn) in cam_rel.items():
        new_poses[c] = Pose(Rn @ Ra, Rn @ ta + s * tn)
    ids = list(state.points)
    pts = dict(state.points)
    if ids:
        P = back(to_a(np.array([state.points[i] for i in ids])))
        pts = {i: P[k] for k, i in enumerate(ids)}
    spl = {sid: Spline(sp.t0, sp.h, back(to_a(sp.ctrl))) for sid, sp in state.splines.items()}
    new = replace(state, poses=new_poses, intr=new_intr, points=pts, splines=spl)
    return new, float(np.sqrt(np.mean(sol.fun**2)))
