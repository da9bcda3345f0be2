"""Experiment (issue 7, focal on degenerate twins): the one-parameter family of metric two-view
reconstructions that explain a twin's correspondences (nearly) equally well, and which
physically motivated priors change along it.

Ground truth only builds the family and scores it (nothing here is a method): exact pinhole
correspondences of ground points and of the moving objects' centres are made from the true
cameras; for each focal f_a = s * f_a_true of camera a, f_b and the relative pose are fitted to
minimise the Sampson error (px); the correspondences are triangulated in that member and
scaled to the true baseline. Printed per member: Sampson RMS (the reprojection cost, which
is what a BA sees), f_b error, and the priors:
- acc: RMS acceleration of the object trajectories (m/s^2, second differences of the
  triangulated centres; the twins' objects move at constant lane speed with a sinusoidal
  lateral wiggle, so the truth is not zero);
- cv: RMS residual (m) of a constant-velocity straight line fitted to each object over 6 s
  windows;
- planes: angle (deg) between the plane fitted to the ground points and the plane fitted to
  the object centres (parallel in truth);
- height_sd: spread (m) of object-centre heights above the ground plane (the same for all
  pedestrians in truth).

    PYTHONPATH=src python benchmarks/experiments/focal_family.py --twin croatia [--pp-centre]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from webcam3d import io
from webcam3d.camera import skew
from webcam3d.recon.planes import fit_plane

REPO = Path(__file__).resolve().parents[2]


def project(K, R, t, X):
    Xc = X @ R.T + t
    uv = Xc @ K.T
    return uv[:, :2] / uv[:, 2:], Xc[:, 2]


def correspondences(twin: Path, dt: float = 0.2, seed: int = 0, wall_y: float = 52.0, wall_x: float = 62.0,
                    wall_h: float = 14.0, ground: tuple = (-70, 70, -60, 90, 0.0)):
    gt = io.read_gt_cameras(twin / "ground_truth")
    (na, (ca, _, _)), (nb, (cb, _, _)) = sorted(gt.items())[:2]
    rng = np.random.default_rng(seed)

    def visible(X):
        ua, za = project(ca.intrinsics.K, ca.pose.R, ca.pose.t, X)
        ub, zb = project(cb.intrinsics.K, cb.pose.R, cb.pose.t, X)
        ok = (za > 0) & (zb > 0)
        for uv, I in ((ua, ca.intrinsics), (ub, cb.intrinsics)):
            ok &= (uv[:, 0] > 0) & (uv[:, 0] < I.width) & (uv[:, 1] > 0) & (uv[:, 1] < I.height)
        return ok, ua, ub

    n = 20000
    G = np.column_stack([rng.uniform(ground[0], ground[1], n), rng.uniform(ground[2], ground[3], n), np.full(n, ground[4])])
    ok, ua, ub = visible(G)
    G = G[ok][:800]
    # facade points (croatia: back row at y = 52, side rows at x = -/+ 42; other twins: none seen)
    W = np.column_stack([rng.uniform(-wall_x, wall_x, n), np.full(n, wall_y), rng.uniform(0, wall_h, n)])
    ok, _, _ = visible(W)
    W = W[ok][:400]
    obj = pd.read_parquet(twin / "ground_truth" / "objects.parquet")
    obj = obj[np.isclose((obj.t / dt) % 1, 0, atol=1e-6) | np.isclose((obj.t / dt) % 1, 1, atol=1e-6)]
    X = obj[["x", "y", "z"]].to_numpy()
    ok, _, _ = visible(X)
    obj = obj[ok]
    return ca, cb, G, W, obj


def member(s: float, ca, cb, xa, xb, x0):
    """Fit f_b and the relative pose with f_a = s * true f_a (pp as given); returns
    (params, sampson px per correspondence)."""
    fa = s * ca.intrinsics.f
    Ka0 = ca.intrinsics.K.copy()

    def F_of(p):
        fb, rv, tp = p[0], p[1:4], p[4:6]
        Ka = Ka0.copy()
        Ka[0, 0] = Ka[1, 1] = fa
        Kb = cb.intrinsics.K.copy()
        Kb[0, 0] = Kb[1, 1] = fb
        t = np.array([np.cos(tp[0]) * np.cos(tp[1]), np.cos(tp[0]) * np.sin(tp[1]), np.sin(tp[0])])
        R = Rotation.from_rotvec(rv).as_matrix()
        return np.linalg.inv(Kb).T @ skew(t) @ R @ np.linalg.inv(Ka), Ka, Kb, R, t

    def res(p):
        F = F_of(p)[0]
        ha = np.column_stack([xa, np.ones(len(xa))])
        hb = np.column_stack([xb, np.ones(len(xb))])
        Fa, Ftb = ha @ F.T, hb @ F
        num = np.sum(hb * Fa, 1)
        den = np.sqrt(Fa[:, 0] ** 2 + Fa[:, 1] ** 2 + Ftb[:, 0] ** 2 + Ftb[:, 1] ** 2)
        return num / den

    r = least_squares(res, x0, x_scale=np.r_[100.0, 0.01, 0.01, 0.01, 0.01, 0.01], method="lm", max_nfev=4000)
    return r.x, res(r.x), F_of(r.x)


def triangulate(Ka, Kb, R, t, xa, xb):
    Pa = Ka @ np.hstack([np.eye(3), np.zeros((3, 1))])
    Pb = Kb @ np.hstack([R, t[:, None]])
    A = np.stack([xa[:, 0:1] * Pa[2] - Pa[0], xa[:, 1:2] * Pa[2] - Pa[1],
                  xb[:, 0:1] * Pb[2] - Pb[0], xb[:, 1:2] * Pb[2] - Pb[1]], 1)
    X = np.linalg.svd(A)[2][:, -1]
    return X[:, :3] / X[:, 3:]


def priors(Xg, Xw, Xo, obj: pd.DataFrame, dt: float) -> dict:
    cg, ng = fit_plane(Xg)
    co, no = fit_plane(Xo)
    ang = np.degrees(np.arccos(min(1.0, abs(ng @ no))))
    wall = np.degrees(np.arcsin(min(1.0, abs(fit_plane(Xw)[1] @ no)))) if len(Xw) > 10 else np.nan
    h = (Xo - cg) @ ng
    acc, cv = [], []
    for _, g in obj.assign(i=np.arange(len(obj))).groupby("object_id"):
        g = g.sort_values("t")
        P = Xo[g.i.to_numpy()]
        tt = g.t.to_numpy()
        if len(tt) < 5:
            continue
        gap = np.diff(tt)
        ok = (np.abs(gap[1:] - dt) < 1e-6) & (np.abs(gap[:-1] - dt) < 1e-6)
        a = (P[2:] - 2 * P[1:-1] + P[:-2]) / dt**2
        acc.append(a[ok])
        w = int(round(6.0 / dt))
        for s0 in range(0, len(tt) - w, w):
            T = tt[s0:s0 + w]
            if T[-1] - T[0] > 6.0 + 1e-6:
                continue
            A = np.column_stack([np.ones(w), T - T.mean()])
            coef = np.linalg.lstsq(A, P[s0:s0 + w], rcond=None)[0]
            cv.append(P[s0:s0 + w] - A @ coef)
    acc = np.concatenate(acc)
    cv = np.concatenate(cv)
    return {"acc": float(np.sqrt(np.mean(np.sum(acc**2, 1)))), "cv": float(np.sqrt(np.mean(np.sum(cv**2, 1)))),
            "planes_deg": ang, "wall_off90_deg": wall, "height_sd": float(np.std(h))}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--twin", default="croatia")
    ap.add_argument("--twins-dir", default="/work/main/results/twins")
    ap.add_argument("--pp-centre", action="store_true", help="fit the family with the principal points at the image centre")
    ap.add_argument("--noise", type=float, default=0.0, help="pixel noise on the correspondences")
    ap.add_argument("--dt", type=float, default=0.2)
    ap.add_argument("--wall", default="52,62,14", help="facade y, half width, height (croatia: 52,62,14; branhot: 172,350,20)")
    ap.add_argument("--ground", default="-70,70,-60,90,0", help="ground box x0,x1,y0,y1,z (branhot quay: -300,300,166,250,0)")
    a = ap.parse_args()
    twin = Path(a.twins_dir) / a.twin
    wy, wx, wh = (float(v) for v in a.wall.split(","))
    ca, cb, G, W, obj = correspondences(twin, a.dt, wall_y=wy, wall_x=wx, wall_h=wh,
                                        ground=tuple(float(v) for v in a.ground.split(",")))
    Xo_true = obj[["x", "y", "z"]].to_numpy()
    X_all = np.vstack([G, W, Xo_true])
    xa, _ = project(ca.intrinsics.K, ca.pose.R, ca.pose.t, X_all)
    xb, _ = project(cb.intrinsics.K, cb.pose.R, cb.pose.t, X_all)
    rng = np.random.default_rng(1)
    xa = xa + rng.normal(0, a.noise, xa.shape)
    xb = xb + rng.normal(0, a.noise, xb.shape)
    if a.pp_centre:
        from dataclasses import replace
        ca = type(ca)(ca.name, replace(ca.intrinsics, cx=ca.intrinsics.width / 2, cy=ca.intrinsics.height / 2), ca.pose)
        cb = type(cb)(cb.name, replace(cb.intrinsics, cx=cb.intrinsics.width / 2, cy=cb.intrinsics.height / 2), cb.pose)
    rel = cb.pose.compose(ca.pose.inverse())
    base = np.linalg.norm(rel.t)
    tn = rel.t / base
    x0 = np.r_[cb.intrinsics.f, Rotation.from_matrix(rel.R).as_rotvec(), np.arcsin(tn[2]), np.arctan2(tn[1], tn[0])]
    print(f"{a.twin}: {len(G)} ground points, {len(W)} facade points, {len(obj)} object samples of {obj.object_id.nunique()} objects; "
          f"pp {'centred' if a.pp_centre else 'true'}; noise {a.noise} px")
    rows = []
    for s in (0.8, 0.9, 0.95, 1.0, 1.05, 1.1, 1.2):
        p, r, (F, Ka, Kb, R, t) = member(s, ca, cb, xa, xb, x0)
        X = triangulate(Ka, Kb, R, t * base, xa, xb)
        Xg, Xw, Xo = X[: len(G)], X[len(G): len(G) + len(W)], X[len(G) + len(W):]
        pr = priors(Xg, Xw, Xo, obj, a.dt)
        R_err = np.degrees(Rotation.from_matrix(R @ rel.R.T).magnitude())
        rows.append({"fa/true": s, "fb/true": p[0] / cb.intrinsics.f, "sampson_rms_px": float(np.sqrt(np.mean(r**2))),
                     "rot_deg": R_err, **pr})
        x0 = p
    print(pd.DataFrame(rows).to_string(index=False, float_format=lambda v: f"{v:.4g}"))


if __name__ == "__main__":
    main()
