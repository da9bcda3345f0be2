"""Experiment (issue 7, static-only focal constraint): along the one-parameter family of two-view
reconstructions that fit a twin's real static matches (nearly) equally well, does the
"Manhattan" relation between the dominant static planes (ground/water perpendicular to
facades, parallel planes parallel) change enough to fix the focal, and is it met at the true
focal?

Ground truth only builds and scores the family (nothing here is a method): the pipeline's
verified static matches of cam0-cam1 (results/<twin>/pairs, learned + SIFT, MAGSAC++) are
undistorted with the true intrinsics and triangulated with the true cameras; matches off by
more than 2 px are dropped. Up to three dominant planes are found in that true structure by
sequential RANSAC exactly as webcam3d.recon.planes.find_relation does for static planes
(threshold 0.5 % of the scene distance, at least 30 points and 15 %). For each family member
(f_a = s * true, f_b and the relative pose fitted to the Sampson error,
benchmarks/focal_family.member) the same point memberships are re-fitted and the angle between
each pair of planes is printed; `off` is its departure from the nearest of 0 / 90 degrees.
A relation is decisive if `off` moves by well over its noise (~0.5 deg) per 5 % focal and is
smallest at s = 1.

    PYTHONPATH=src python benchmarks/experiments/static_plane_family.py --twin croatia [--results results]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

sys.path.insert(0, str(Path(__file__).resolve().parent))
from focal_family import member, triangulate  # noqa: E402

from webcam3d import io  # noqa: E402
from webcam3d.recon.inputs import load_problem  # noqa: E402
from webcam3d.recon.planes import angle_deg, fit_plane, ransac_plane  # noqa: E402
from webcam3d.recon.sfm import static_pair_correspondences  # noqa: E402


def true_structure(results: Path, twin: Path, name: str, estimator: str = "magsac"):
    """(cam a, cam b, pinhole pixels xa, xb [N x 2], true 3D points [N x 3]) of the verified
    static matches of the twin's first pair that the true cameras confirm (< 2 px)."""
    gt = io.read_gt_cameras(twin / "ground_truth")
    ds = results / name
    cams = sorted(p.name for p in (ds / "cams").iterdir())
    meta = {c: io.read_json(ds / "cams" / c / "camera.json") for c in cams}
    problem, _ = load_problem(ds, meta, "single", estimator, ["sift", "learned"])
    _, ua, ub = static_pair_correspondences(problem, 0, 1)
    ca, cb = gt[problem.names[0]][0], gt[problem.names[1]][0]
    xa, xb = ca.intrinsics.undistort_pixels(ua), cb.intrinsics.undistort_pixels(ub)
    rel = cb.pose.compose(ca.pose.inverse())
    X = triangulate(ca.intrinsics.K, cb.intrinsics.K, rel.R, rel.t, xa, xb)  # cam a frame
    Xw = (X - ca.pose.t) @ ca.pose.R  # world
    err = []
    for cam, x in ((ca, xa), (cb, xb)):
        Xc = Xw @ cam.pose.R.T + cam.pose.t
        uv = Xc @ cam.intrinsics.K.T
        err.append(np.linalg.norm(uv[:, :2] / uv[:, 2:] - x, axis=1))
    ok = (np.maximum(*err) < 2.0) & np.isfinite(Xw).all(1)
    return ca, cb, xa[ok], xb[ok], Xw[ok]


def dominant_planes(X: np.ndarray, C: np.ndarray, thr_rel: float = 0.005, max_planes: int = 3,
                    min_points: int = 30, min_frac: float = 0.15, seed: int = 0) -> list[np.ndarray]:
    """Member masks of up to max_planes planes (sequential RANSAC, planes.find_relation's rules)."""
    rng = np.random.default_rng(seed)
    scale = float(np.median(np.linalg.norm(X[None] - C[:, None], axis=2)))
    left = np.ones(len(X), bool)
    out = []
    for _ in range(max_planes):
        need = max(min_points, int(np.ceil(min_frac * len(X))))
        if left.sum() < need:
            break
        m = np.zeros(len(X), bool)
        m[np.flatnonzero(left)] = ransac_plane(X[left], thr_rel * scale, rng)
        if m.sum() < need:
            break
        left &= ~m
        out.append(m)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--twin", default="croatia")
    ap.add_argument("--results", default="/work/main/results")
    ap.add_argument("--twins-dir", default="/work/main/results/twins")
    ap.add_argument("--min-frac", type=float, default=0.15, help="smallest plane, fraction of the points (find_relation: 0.15)")
    a = ap.parse_args()
    ca, cb, xa, xb, Xw = true_structure(Path(a.results), Path(a.twins_dir) / a.twin, a.twin)
    C = np.array([ca.pose.centre, cb.pose.centre])
    planes = dominant_planes(Xw, C, min_frac=a.min_frac)
    print(f"{a.twin}: {len(Xw)} static matches confirmed by the true cameras; {len(planes)} dominant planes of >= {a.min_frac:.0%} of them")
    for i, m in enumerate(planes):
        _, n = fit_plane(Xw[m])
        print(f"  plane {i}: {m.sum()} points, normal {np.round(n, 3)}, {angle_deg(n, np.array([0, 0, 1.0])):.1f} deg from level")
    if len(planes) < 2:
        print("  fewer than two dominant static planes: no static plane relation to test")
        return
    rel = cb.pose.compose(ca.pose.inverse())
    base = np.linalg.norm(rel.t)
    tn = rel.t / base
    x0 = np.r_[cb.intrinsics.f, Rotation.from_matrix(rel.R).as_rotvec(), np.arcsin(tn[2]), np.arctan2(tn[1], tn[0])]
    pairs = [(i, j) for i in range(len(planes)) for j in range(i + 1, len(planes))]
    rows = []
    for s in (0.8, 0.9, 0.95, 1.0, 1.05, 1.1, 1.2):
        p, r, (F, Ka, Kb, R, t) = member(s, ca, cb, xa, xb, x0)  # every member from the truth
        X = triangulate(Ka, Kb, R, t * base, xa, xb)
        row = {"fa/true": s, "fb/true": p[0] / cb.intrinsics.f, "sampson_rms_px": float(np.sqrt(np.mean(r**2))),
               "rot_deg": float(np.degrees(Rotation.from_matrix(R @ rel.R.T).magnitude()))}
        for i, j in pairs:
            ang = angle_deg(fit_plane(X[planes[i]])[1], fit_plane(X[planes[j]])[1])
            row[f"angle{i}{j}"] = ang
            row[f"off{i}{j}"] = min(ang, 90.0 - ang)
        rows.append(row)
    df = pd.DataFrame(rows)
    print(df.to_string(index=False, float_format=lambda v: f"{v:.4g}"))
    for i, j in pairs:
        off = df[f"off{i}{j}"].to_numpy()
        at = dict(zip(df["fa/true"], off))
        slope = 0.5 * (abs(at[1.05] - at[1.0]) + abs(at[0.95] - at[1.0]))
        print(f"  planes {i}-{j}: off {at[1.0]:.2f} deg at the truth, {slope:.2f} deg per 5 % focal, "
              f"minimum at fa/true {df['fa/true'][int(np.argmin(off))]:.2f}")


if __name__ == "__main__":
    main()
