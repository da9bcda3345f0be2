"""Reconstruction benchmark (issue 7).

    PYTHONPATH=src nice -n 10 python benchmarks/reconstruction.py [twins|oracle|rerun|drone|all] [--sync gt|estimated]

`rerun` reconstructs every variant again on a finished job's stage outputs (--results, e.g.
/work/main/results) into --work with this checkout's code; `oracle` runs the twins with
perturbed ground truth standing in for tracking, sync and calibration (see oracle_inputs) while the matching stage is real; `twins` reads the
workflow's own results.

(1) twins: every variant of every twin from results/<twin>/variants/*/metrics.json (run the
    workflow first: snakemake --cores 2 results/<twin>/reconstruction), with the acceptance
    checks; (2) drone dataset3 (6 cameras, real detections; --dataset 1: 4 cameras), dynamic only
    (DO), once with the given intrinsics held fixed and once with them as a prior: registered
    cameras, median 3D error against RTK after a time-aware similarity alignment (rtk.txt has no
    time column: 5 Hz samples, rate and offset to the reference clock fitted, see
    rtk_time_alignment), camera centres against the surveyed ones, sync error, runtime.
"""

from __future__ import annotations

import argparse
import itertools
import json
import logging
import os
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from scipy.spatial import cKDTree

from webcam3d import io
from webcam3d.camera import Intrinsics
from webcam3d.evaluation.reconstruction import umeyama
from webcam3d.recon.main import parse_variant, run_variant
from webcam3d.recon.output import trajectories_table
from webcam3d.recon.problem import CameraInit, DynamicObs, Problem
from webcam3d.recon.sfm import ReconOptions

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "data" / "real"  # ../shared/data/real beside the repository
DRONE = REAL / "drone"

# dataset3/README.md, row "Ref. camera 0": frame i of cam0 <-> frame alpha * i + beta of cam k
GT_ALPHA = [1.0000, 0.5005, 0.4960, 0.4171, 0.5000, 0.8341]
GT_BETA = [0.00, 1013.95, 546.98, 251.16, 961.02, 137.51]
CALIB = {"gopro3": "gopro3/gopro3.json", "mate7": "mate7/mate7.json", "mate10": "mate10/mate10_1.json",
         "sony5n_1440x1080": "sony5n_1440x1080/sony5n_1440x1080.json", "sony5100": "sony5100/sony5100.json",
         "sonyG": "sonyG/sonyG_2.json", "iphone6": "iphone6/iphone6.json", "p20pro": "p20pro/p20pro.json",
         "sony5n_1920x1080": "sony5n_1920x1080/sony5n_1920x1080.json"}
# Two calibrations of a camera: mate10_1 and _2 differ only in fps (_1's 29.73 agrees with the
# dataset3 tables, as in benchmarks/sync.py). sonyG_1 (f 1506) and _2 (f 1462) differ by 3 % in focal: with
# the intrinsics as a prior the data pull sonyG's focal to 1497-1512 on dataset1 and to 1451 on
# dataset3, so dataset1/2 (the same four cameras) take _1 and dataset3 _2. The RTK errors agree (fixed
# intrinsics: dataset1 0.028 m with _1 vs 0.031 m with _2; dataset3 0.176 m with _1 vs 0.161 m with _2).
CALIB_BY_DATASET = {1: {"sonyG": "sonyG/sonyG_1.json"}, 2: {"sonyG": "sonyG/sonyG_1.json"}}
CAMPOS_ROWS = [0, 3, 2, 4, 1, 5]  # README note: campos.txt rows are cams 0, 3, 2, 4, 1, 5


# ---------------------------------------------------------------- drone data
def drone_cameras(ds: Path) -> list[tuple[str, dict]]:
    out = []
    for line in (ds / "cameras.txt").read_text().splitlines():
        if "-" in line:
            cam, model = (s.strip() for s in line.split("-", 1))
            calib = CALIB | CALIB_BY_DATASET.get(int(ds.name.removeprefix("dataset")), {})
            out.append((cam, json.loads((DRONE / "calibration" / calib[model]).read_text())))
    return out


def gt_sync(fps0: float) -> list[tuple[float, float]]:
    """(alpha, beta) per camera on cam0's clock (s): t = (j - b) / (a fps0)."""
    return [(1.0 / (a * fps0), -b / (a * fps0)) for a, b in zip(GT_ALPHA, GT_BETA)]


def drone_problem(ds: Path, prior: str, sync: list[tuple[float, float]]) -> Problem:
    """Detections undistorted with the OpenCV calibration into a pinhole camera with
    f = (fx + fy) / 2 and the calibrated principal point; k = 0."""
    cams, o, c_, fr, uv = [], [], [], [], []
    for i, (name, cal) in enumerate(drone_cameras(ds)):
        K = np.array(cal["K-matrix"], float)
        dist = np.array(cal["distCoeff"], float)
        w, h = cal["resolution"]
        f = 0.5 * (K[0, 0] + K[1, 1])
        tr = io.read_supplied_tracks(ds / "detections" / f"{name}.txt")
        pts = tr[["x", "y"]].to_numpy(float).reshape(-1, 1, 2)
        xn = cv2.undistortPoints(pts, K, dist).reshape(-1, 2)
        # COLMAP pixel convention: the OpenCV principal point is in 0-based pixel centres
        px = xn * f + [K[0, 2] + 0.5, K[1, 2] + 0.5]
        intr = Intrinsics(int(w), int(h), f, K[0, 2] + 0.5, K[1, 2] + 0.5, 0.0)
        cams.append(CameraInit(name, intr, float(cal["fps"]), sync[i][0], sync[i][1], prior))
        o.append(np.zeros(len(tr), np.int64))
        c_.append(np.full(len(tr), i))
        fr.append(tr.frame.to_numpy(float))
        uv.append(px)
    return Problem(cams, 0, dynamic=DynamicObs(np.concatenate(o), np.concatenate(c_), np.concatenate(fr), np.concatenate(uv)))


def icp_similarity(src: np.ndarray, dst: np.ndarray, iters: int = 60) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """Similarity aligning point set src to point set dst (no correspondences): multi-start
    ICP over rotations about the principal axes. Returns (s, R, t, nearest distances)."""
    tree = cKDTree(dst)
    best = None
    mu_s, mu_d = src.mean(0), dst.mean(0)
    scale0 = np.sqrt(((dst - mu_d) ** 2).sum(1).mean() / ((src - mu_s) ** 2).sum(1).mean())
    _, _, Vs = np.linalg.svd(src - mu_s, full_matrices=False)
    _, _, Vd = np.linalg.svd(dst - mu_d, full_matrices=False)
    for signs in itertools.product([1, -1], repeat=3):
        R0 = Vd.T @ np.diag(signs) @ Vs
        if np.linalg.det(R0) < 0:
            continue
        s, R, t = scale0, R0, mu_d - scale0 * R0 @ mu_s
        for _ in range(iters):
            Y = s * src @ R.T + t
            d, j = tree.query(Y)
            keep = d <= np.percentile(d, 90)
            s, R, t = umeyama(src[keep], dst[j[keep]])
        d, _ = tree.query(s * src @ R.T + t)
        if best is None or np.median(d) < np.median(best[3]):
            best = (s, R, t, d)
    return best


def polyline_distance(P: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance of points P [N x 3] to the polyline through `line` [M x 3] (nearest segments)."""
    tree = cKDTree(line)
    _, j = tree.query(P, k=4)
    best = np.full(len(P), np.inf)
    for jj in j.T:
        for a, b in ((np.maximum(jj - 1, 0), jj), (jj, np.minimum(jj + 1, len(line) - 1))):
            A, B = line[a], line[b]
            AB = B - A
            L = np.maximum((AB**2).sum(1), 1e-12)
            u = np.clip(((P - A) * AB).sum(1) / L, 0, 1)
            best = np.minimum(best, np.linalg.norm(P - (A + u[:, None] * AB), axis=1))
    return best


RTK_HZ = 5.0  # nominal RTK rate: rtk.txt has no time column; the peer's config maps one sample to 5.95
# frames of a 29.75 fps camera (gps_alpha), and the drone speeds only fit 5 Hz (steps <= 1.45 m)


def spline_sampler(problem: Problem, state) -> tuple:
    """(sample(t) -> [N x 3] positions at reference-clock times t, NaN where no spline is supported by
    inlier observations of registered cameras; list of (t_start, t_end) of those supports)."""
    from webcam3d.recon.ba import spline_assignment

    sid, t = spline_assignment(problem, state)
    inl = state.dynamic_inlier if state.dynamic_inlier is not None else np.ones(len(t), bool)
    spans = []
    for s, sp in state.splines.items():
        ts = t[(sid == s) & inl & np.isin(problem.dynamic.cam, list(state.poses))]
        if len(ts) >= 2:
            spans.append((s, max(ts.min(), sp.t0), min(ts.max(), sp.t_end)))

    def sample(tq: np.ndarray) -> np.ndarray:
        out = np.full((len(tq), 3), np.nan)
        for s, a, b in spans:
            m = (tq >= a) & (tq <= b)
            if m.any():
                out[m] = state.splines[s].evaluate(tq[m])
        return out
    return sample, [(a, b) for _, a, b in spans]


def _sim_errors(P: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, tuple]:
    s, R, t = umeyama(P, G)
    return np.linalg.norm(s * P @ R.T + t - G, axis=1), (s, R, t)


def sliding_similarity_rms(P: np.ndarray, G: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For every offset k of G [M x 3] along P [L x 3] (NaN rows = no data, L >= M): the number of
    valid pairs (P[k + i], G[i]) and the RMS residual of the least-squares similarity of P onto G over
    them (Umeyama in closed form from sliding moments, FFT correlations). Returns (n [K], rms [K]),
    K = L - M + 1."""
    from scipy.signal import correlate

    w = (~np.isnan(P[:, 0])).astype(float)
    Pz = np.where(w[:, None] > 0, P, 0.0)
    one = np.ones(len(G))

    def corr(a, v):
        return correlate(a, v, mode="valid", method="fft")
    n = np.maximum(np.rint(corr(w, one)), 0)
    nn = np.maximum(n, 1)
    mp = np.stack([corr(Pz[:, i], one) for i in range(3)], 1) / nn[:, None]
    mg = np.stack([corr(w, G[:, i]) for i in range(3)], 1) / nn[:, None]
    vp = corr((Pz**2).sum(1), one) / nn - (mp**2).sum(1)
    vg = corr(w, (G**2).sum(1)) / nn - (mg**2).sum(1)
    S = np.stack([np.stack([corr(Pz[:, j], G[:, i]) for j in range(3)], 1) for i in range(3)], 1) / nn[:, None, None]
    S -= mg[:, :, None] * mp[:, None, :]
    U, D, Vt = np.linalg.svd(S)
    D[:, 2] *= np.sign(np.linalg.det(U) * np.linalg.det(Vt))
    rms = np.sqrt(np.maximum(vg - D.sum(1) ** 2 / np.maximum(vp, 1e-300), 0))
    return n, rms


def rtk_time_alignment(sample, spans: list[tuple[float, float]], rtk: np.ndarray, rate0: float = RTK_HZ,
                       min_overlap: float = 0.5, candidates: int = 12) -> dict:
    """Align the reconstructed trajectory to the RTK track in time and space, as the peer's align_gt:
    RTK sample i is at reference-clock time t_i = i / rate + offset. Coarse: for each offset on a
    1/(4 rate0) grid whose overlap covers >= min_overlap of the reconstructed time, the RMS of the
    similarity fit of the spline points at t_i onto rtk[i] (sliding_similarity_rms); the best
    `candidates` offsets (>= 2 s apart) are scored by the median error of their fit (umeyama), and
    the best median is refined over (rate, offset) by robust least squares. Returns point-to-point
    errors at the overlapping samples (metres) with the rate, offset, similarity and sample count.
    sample(t) -> [N x 3] (NaN outside the reconstruction); rtk [M x 3] metres."""
    from scipy.optimize import least_squares

    t_lo, t_hi = min(a for a, _ in spans), max(b for _, b in spans)
    covered = sum(b - a for a, b in spans)
    idx = np.arange(len(rtk))
    offs, rmss = [], []
    for phase in range(4):  # a grid of step 1/rate0 per phase
        g0 = t_lo - len(rtk) / rate0 + phase / (4 * rate0)
        grid = g0 + np.arange(int((t_hi - g0) * rate0) + len(rtk) + 2) / rate0
        n, rms = sliding_similarity_rms(sample(grid), rtk)
        good = n >= max(10, min_overlap * covered * rate0)
        offs.append(grid[: len(n)][good])
        rmss.append(rms[good])
    offs, rmss = np.concatenate(offs), np.concatenate(rmss)
    if not len(offs):
        return {"status": "failed", "reason": "no RTK offset overlaps half the reconstruction"}
    best, tried = None, []
    for k in np.argsort(rmss):
        if len(tried) == candidates:
            break
        if any(abs(offs[k] - o) < 2.0 for o in tried):
            continue
        tried.append(offs[k])
        P = sample(idx / rate0 + offs[k])
        v = ~np.isnan(P[:, 0])
        med = float(np.median(_sim_errors(P[v], rtk[v])[0]))
        if best is None or med < best[0]:
            best = (med, offs[k])
    keep0 = ~np.isnan(sample(idx / rate0 + best[1])[:, 0])

    def errors(x):
        P = sample(idx / x[0] + x[1])
        v = keep0 & ~np.isnan(P[:, 0])
        e, sim = _sim_errors(P[v], rtk[v])
        return e, v, sim

    def resid(x):
        e, v, _ = errors(x)
        r = np.zeros(len(rtk))
        r[v] = e
        r[keep0 & ~v] = np.median(e)  # a sample that leaves the support costs a typical error
        return r[keep0]
    ls = least_squares(resid, [rate0, best[1]], loss="soft_l1", f_scale=0.1, diff_step=[1e-6, 1e-5],
                       x_scale=[1e-3, 0.1])
    e, v, sim = errors(ls.x)
    return {"status": "ok", "rate_hz": float(ls.x[0]), "offset_s": float(ls.x[1]), "samples": int(v.sum()),
            "coarse_median_m": best[0], "scale": sim[0], "similarity": sim, "errors": e, "rtk_index": idx[v],
            "median_m": float(np.median(e)), "mean_m": float(e.mean()), "p90_m": float(np.percentile(e, 90))}


def rtk_reprojection(problem: Problem, state, al: dict, rtk: np.ndarray,
                     shifts_frames: np.ndarray = np.arange(-10, 10.01, 0.5)) -> dict[str, dict]:
    """Per registered camera: median pixel distance between the RTK positions (mapped into the
    reconstruction by the inverse of the alignment similarity) projected by the estimated camera and
    the detections interpolated to the same time (within 0.1 s of a detection, undistorted pinhole
    px), and the shift of that camera's clock (frames, on shifts_frames) that minimises it.
    Independent of the spline: it says whether RTK and the 2D labels agree under our cameras and
    sync (the shift is biased towards 0, the poses were fitted with this sync)."""
    from webcam3d.camera import Camera

    s, R, t = al["similarity"]
    i = al["rtk_index"]
    X = (rtk[i] - t) @ R / s
    ti = i / al["rate_hz"] + al["offset_s"]
    dyn = problem.dynamic
    out = {}
    for c in sorted(state.poses):
        m = dyn.cam == c
        if state.dynamic_inlier is not None:
            m &= state.dynamic_inlier
        a, b = state.sync[c]
        f, cx, cy, _ = state.intr[c]
        cam = Camera(problem.names[c], Intrinsics(problem.cams[c].intrinsics.width, problem.cams[c].intrinsics.height,
                                                  f, cx, cy, 0.0), state.poses[c])
        uvp, depth = cam.project(X)
        med = []
        for sh in shifts_frames:
            tc = a * dyn.frame[m] + b + sh / problem.cams[c].fps
            o = np.argsort(tc)
            tc, uv = tc[o], dyn.uv[m][o]
            j = np.clip(np.searchsorted(tc, ti), 1, len(tc) - 1)
            near = np.minimum(np.abs(tc[j] - ti), np.abs(tc[j - 1] - ti)) <= 0.1
            w = np.clip((ti - tc[j - 1]) / np.maximum(tc[j] - tc[j - 1], 1e-9), 0, 1)[:, None]
            d = np.linalg.norm(uvp - ((1 - w) * uv[j - 1] + w * uv[j]), axis=1)[near & (depth > 0)]
            med.append(np.median(d) if len(d) else np.inf)
        k0 = int(np.argmin(np.abs(shifts_frames)))
        out[problem.names[c]] = {"median_px": float(med[k0]), "best_shift_frames": float(shifts_frames[np.argmin(med)]),
                                 "median_px_at_best": float(min(med))}
    return out


def rtk_resection(problem: Problem, state, al: dict, rtk: np.ndarray, window_s: float = 2.0) -> dict[str, dict]:
    """Per registered camera, a reference built from the RTK track and that camera's 2D labels alone,
    with the given intrinsics: its pose by PnP (RANSAC + LM) onto the RTK positions at the labels'
    times, and the correction (delta s, rate epsilon) of its clock t = alpha (1 + eps) j + beta + delta
    that minimises the PnP reprojection error (mean of squares truncated at 4 px; delta on a 0.05 s grid within window_s of our
    sync, then Nelder-Mead). RTK positions at reference time t: linear interpolation of rtk at index
    (t - offset) * rate (al). Reports delta in frames at the camera's median label, the same relative to
    the reference camera (our sync error against this reference), the PnP median px, and the distance
    of our camera centre (through al's similarity) from the resected one (m, RTK frame)."""
    from scipy.optimize import minimize

    s, R, t = al["similarity"]
    dyn = problem.dynamic
    out, fit = {}, {}

    def rtk_at(tq):
        x = (tq - al["offset_s"]) * al["rate_hz"]
        X = np.full((len(tq), 3), np.nan)
        ok = (x >= 0) & (x <= len(rtk) - 1)
        i = np.clip(np.floor(x[ok]).astype(int), 0, len(rtk) - 2)
        w = (x[ok] - i)[:, None]
        X[ok] = (1 - w) * rtk[i] + w * rtk[i + 1]
        return X
    for c in sorted(state.poses):
        m = dyn.cam == c
        j, uv = dyn.frame[m], dyn.uv[m]
        a, b = state.sync[c]
        ci = problem.cams[c].intrinsics
        K = np.array([[ci.f, 0, ci.cx], [0, ci.f, ci.cy], [0, 0, 1.0]])
        jm = float(np.median(j))

        def pnp(x, full=False):
            X = rtk_at(a * (1 + x[1] * 1e-4) * (j - jm) + a * jm + b + x[0])
            ok = np.flatnonzero(~np.isnan(X[:, 0]))
            if len(ok) < 0.5 * len(j) or len(ok) < 20:
                return (np.inf,) if not full else None
            sub = ok[:: max(1, len(ok) // 800)]
            r = cv2.solvePnPRansac(X[sub], uv[sub], K, None, iterationsCount=200, reprojectionError=4.0,
                                   flags=cv2.SOLVEPNP_EPNP)
            if not r[0] or r[3] is None or len(r[3]) < 6:
                return (np.inf,) if not full else None
            inl = sub[r[3][:, 0]]
            rv, tv = cv2.solvePnPRefineLM(X[inl], uv[inl], K, None, r[1], r[2])
            e = np.linalg.norm(cv2.projectPoints(X[ok], rv, tv, K, None)[0][:, 0] - uv[ok], axis=1)
            return float(np.mean(np.minimum(e, 4.0) ** 2)), rv, tv, float(np.median(e))
        grid = np.arange(-window_s, window_s + 1e-9, 0.05)
        d0 = grid[int(np.argmin([pnp([d, 0.0])[0] for d in grid]))]
        o = minimize(lambda x: pnp(x)[0], [d0, 0.0], method="Nelder-Mead",
                     options={"xatol": 1e-4, "fatol": 1e-4, "initial_simplex": [[d0, 0], [d0 + 0.03, 0], [d0, 1.0]]})
        r = pnp(o.x, full=True)
        if r is None:
            out[problem.names[c]] = {"status": "failed"}
            continue
        Rc = cv2.Rodrigues(r[1])[0]
        C_res = (-Rc.T @ r[2]).ravel()
        C_our = s * R @ state.poses[c].centre + t
        fit[c] = (a, b, jm, float(o.x[0]), float(o.x[1] * 1e-4), j)
        out[problem.names[c]] = {"delta_frames": float(o.x[0] / a), "rate_eps": float(o.x[1] * 1e-4),
                                 "at_window_edge": bool(abs(o.x[0]) > window_s - 0.05), "pnp_median_px": r[3],
                                 "centre_m": float(np.linalg.norm(C_our - C_res)), "delta_s": float(o.x[0])}
    ref = out.get(problem.names[problem.ref], {}).get("delta_s")
    for c in sorted(state.poses):
        v = out[problem.names[c]]
        if "delta_s" in v and ref is not None:
            v["sync_err_frames"] = float((ref - v["delta_s"]) / state.sync[c][0])  # ours minus the reference
        if c in fit and problem.ref in fit:
            # over every label of the camera: its clock correction (offset + rate) minus the reference
            # camera's at the same time, in frames of the camera
            a, b, jm, d, eps, j = fit[c]
            a0, b0, jm0, d0, eps0, _ = fit[problem.ref]
            t = a * j + b
            e = ((d0 + a0 * eps0 * ((t - b0) / a0 - jm0)) - (d + a * eps * (j - jm))) / a
            v["sync_err_frames_mean"], v["sync_err_frames_max"] = float(np.abs(e).mean()), float(np.abs(e).max())
    return out


def drone_eval(problem: Problem, res, ds: Path) -> dict:
    """3D error against RTK after a time-aware similarity alignment (rtk_time_alignment), the RTK
    reprojection per camera; on dataset3 also camera centres against the surveyed positions and
    sync against the README tables. The old time-free ICP + polyline distance is kept as
    icp_polyline_median_m for comparison: on dataset1 (RTK 11 min long, the cameras see 2.5 min of
    it) its multi-start ICP lands in a wrong minimum (scale 16.8 vs 22.8) and reads 0.56 m."""
    st = res.state
    rtk = np.loadtxt(ds / "trajectory" / "rtk.txt", comments="#")
    sample, spans = spline_sampler(problem, st)
    al = rtk_time_alignment(sample, spans, rtk)
    if al["status"] != "ok":
        raise SystemExit(f"RTK alignment failed: {al['reason']}")
    traj = trajectories_table(problem, st)
    X = traj[["x", "y", "z"]].to_numpy(float)
    s_icp, R_icp, t_icp, _ = icp_similarity(X, rtk)
    d_icp = polyline_distance(s_icp * X @ R_icp.T + t_icp, rtk)
    out = {"rtk_samples": al["samples"], "rtk_median_m": al["median_m"], "rtk_mean_m": al["mean_m"],
           "rtk_p90_m": al["p90_m"], "rtk_rate_hz": al["rate_hz"], "rtk_offset_s": al["offset_s"],
           "rtk_scale": al["scale"], "rtk_reprojection_px": rtk_reprojection(problem, st, al, rtk),
           "rtk_resection": rtk_resection(problem, st, al, rtk),
           "icp_polyline_median_m": float(np.median(d_icp)), "icp_scale": float(s_icp)}
    if not (ds / "camera-locations").is_dir():  # dataset1/2: no surveyed cameras, no sync tables
        return out
    campos = np.loadtxt(ds / "camera-locations" / "campos.txt")
    names = problem.names
    reg = sorted(st.poses)
    C = np.array([st.poses[c].centre for c in reg])
    # camera centres: rows per the README note, checked against every ordering
    def fit(rows):
        G = campos[rows]
        s2, R2, t2 = umeyama(C, G)
        return np.linalg.norm(s2 * C @ R2.T + t2 - G, axis=1)
    order = {cam: row for row, cam in enumerate(CAMPOS_ROWS)}
    rows = [order[c] for c in reg]
    e = fit(rows)
    perms = sorted(itertools.permutations(range(len(campos)), len(reg)), key=lambda p: fit(list(p)).mean())
    out["camera_centre_error_m"] = {names[c]: float(v) for c, v in zip(reg, e)}
    out["camera_centre_mean_m"] = float(e.mean())
    out["campos_best_order_matches_readme"] = list(perms[0]) == rows
    fps0 = problem.cams[0].fps
    gs = gt_sync(fps0)
    se = {}
    for c in reg:
        fr = problem.dynamic.frame[problem.dynamic.cam == c]
        j = np.array([fr.min(), fr.max()])
        a, b = st.sync[c]
        se[names[c]] = float(np.abs((a * j + b) - (gs[c][0] * j + gs[c][1])).max() * problem.cams[c].fps)
    out["sync_error_frames_vs_readme"] = se
    return out


# drone data (one object, labels on every frame), measured on dataset1 (docs/benchmarks/): the
# search at a coarser grid (0.4 s) and cheaper model fits on the coarse and fine grids, F only (the
# drone's path is not planar); the refinement (sub-frame accuracy) as in the defaults
DRONE_FAST_SYNC = {"models": ["F"], "coarse_step_s": 0.4, "coarse_ransac_iters": 30, "coarse_max_points": 80,
                   "coarse_max_samples": 200, "fine_coarsen": 3, "ransac_iters": 100, "max_points": 300,
                   "fine_max_samples": 1000}
_SYNC_DATA: dict = {}  # detections per camera for the forked sync workers (undistort closures do not pickle)


def _sync_one(job: tuple) -> tuple:
    from webcam3d.sync import sync_pair

    a, b, conf = job
    (ta, fa, ua), (tb, fb, ub) = _SYNC_DATA[a], _SYNC_DATA[b]
    c0 = time.process_time()
    r = sync_pair(ta, tb, fa, fb, conf, None, ua, ub, names=(a, b))
    return (a, b), r | {"benchmark_cpu_s": time.process_time() - c0}


def estimated_sync(ds: Path, names: list[str], sync_conf: dict | None = None,
                   jobs: int = 1) -> tuple[list[tuple[float, float]], dict]:
    """(alpha, beta) per camera on cam0's clock, estimated by webcam3d.sync from the detections
    alone (no offsets given), and the joint solve's record. Every pair, as the workflow does
    (config: all pairs), so that ambiguous pairs' candidates can be checked around cycles
    (solve_cameras); `jobs` pairs at a time (processes, as snakemake --cores).
    A camera whose sync failed stops the benchmark with the reason: the issue asks for all.
    sync_conf: SyncConf overrides (e.g. DRONE_FAST_SYNC)."""
    import multiprocessing as mp

    from webcam3d.sync import SyncConf, solve_cameras

    sys.path.insert(0, str(REPO / "benchmarks"))
    from sync import drone_camera  # noqa: E402  (benchmarks/sync.py: detections + undistortion)

    models = [ln.split("-")[1].strip() for ln in (ds / "cameras.txt").read_text().splitlines() if ln.strip()]
    _SYNC_DATA.clear()
    _SYNC_DATA.update({c: drone_camera(ds, k, m) for k, (c, m) in enumerate(zip(names, models))})
    conf, fps = SyncConf.from_dict(sync_conf), {c: _SYNC_DATA[c][1] for c in names}
    todo = [(a, b, conf) for i, a in enumerate(names) for b in names[i + 1:]]
    if jobs > 1:
        with mp.get_context("fork").Pool(jobs) as pool:
            pairs = dict(pool.map(_sync_one, todo, chunksize=1))
    else:
        pairs = dict(map(_sync_one, todo))
    glob = solve_cameras(names, fps, pairs)  # the workflow's default cycle tolerance
    glob["pairs_cpu_s"] = sum(r["benchmark_cpu_s"] for r in pairs.values()) if jobs > 1 else 0.0
    print(f"sync pairs: " + ", ".join(f"{a}__{b} {r['status']}" + (f" (candidate {r['candidate']['status']}, "
                                                                   f"peak ratio {r['peak_ratio']:.2f})" if "candidate" in r else "")
                                      for (a, b), r in pairs.items()), flush=True)
    print(f"candidate edges accepted by cycle consistency: {glob['pairs_accepted_by_cycles'] or 'none'}; "
          f"rejected in the joint solve: {glob['pairs_rejected'] or 'none'}", flush=True)
    bad = {c: g["reason"] for c, g in glob["cameras"].items() if g["status"] != "ok"}
    if bad:
        raise SystemExit(f"estimated sync failed for {bad}")
    return [(glob["cameras"][c]["alpha"], glob["cameras"][c]["beta"]) for c in names], glob


def drone(sync_mode: str, knot: float, priors: list[str] | None = None, conf: dict | None = None,
          dataset: int = 3, sync_conf: dict | None = None, jobs: int = 1) -> pd.DataFrame:
    ds = DRONE / f"dataset{dataset}"
    if sync_mode == "gt" and dataset != 3:
        raise SystemExit(f"dataset{dataset} has no ground-truth synchronisation: run with --sync estimated")
    cams = drone_cameras(ds)
    fps0 = float(cams[0][1]["fps"])
    sync_s = {"wall": 0.0, "cpu": 0.0}
    if sync_mode == "gt":
        sync = gt_sync(fps0)
    else:
        t, c = time.perf_counter(), time.process_time()
        sync, glob = estimated_sync(ds, [name for name, _ in cams], sync_conf, jobs)
        sync_s = {"wall": time.perf_counter() - t, "cpu": time.process_time() - c + glob["pairs_cpu_s"]}  # + workers
        print(f"estimated sync: {sync_s['wall']:.1f} s wall, {sync_s['cpu']:.1f} s CPU ({jobs} jobs), "
              f"load {os.getloadavg()[0]:.2f}", flush=True)
    rows = []
    for prior in priors or ("fixed", "weak"):
        p = drone_problem(ds, prior, sync)
        kw = dict(setting="DO", knot_spacing_s=knot, f_prior_rel=0.05, k_prior=0.05, gap_split_s=1.0,
                  motion_sigma_rel=0.002, outlier_px=5.0, init_thr_px=3.0, max_iterations=30) | (conf or {})
        opts = ReconOptions(**kw)
        t0 = time.perf_counter()
        res, m = run_variant(p, opts)
        wall = time.perf_counter() - t0
        print(f"BA ({prior} intrinsics): {wall:.1f} s wall, {m.get('cpu_seconds', float('nan')):.1f} s CPU; "
              f"sync + BA {sync_s['wall'] + wall:.1f} s wall, load {os.getloadavg()[0]:.2f}", flush=True)
        if res is None:
            rows.append({"intrinsics": prior, "status": m["status"], "reason": m["reason"], "seconds": wall})
            continue
        te = time.perf_counter()
        ev = drone_eval(p, res, ds)
        ev["eval_seconds"] = time.perf_counter() - te
        rows.append({"intrinsics": prior, "status": m["status"], "registered": len(m["registered"]),
                     "median_3d_m": ev["rtk_median_m"], "mean_3d_m": ev["rtk_mean_m"],
                     "cam_centre_mean_m": ev.get("camera_centre_mean_m"),
                     "max_sync_err_frames": max(ev.get("sync_error_frames_vs_readme", {"-": np.nan}).values()),
                     "icp_polyline_median_m": ev["icp_polyline_median_m"],
                     "rtk_reproj_px_max": max(v["median_px"] for v in ev["rtk_reprojection_px"].values()),
                     "sync_err_vs_resection_frames": float(np.nanmax([abs(v.get("sync_err_frames", np.nan)) for v in ev["rtk_resection"].values()])),
                     "centre_vs_resection_m": float(np.nanmean([v.get("centre_m", np.nan) for v in ev["rtk_resection"].values()])),
                     "e_traj_median_px": m["e_traj"]["all"]["median"], "seconds": wall,
                     "sync_seconds": sync_s["wall"], "sync_cpu_seconds": sync_s["cpu"],
                     "cpu_seconds": m.get("cpu_seconds"),
                     "detail": ev, "focal": {k: v[0] for k, v in m["intrinsics"].items()}})
        print(json.dumps(rows[-1], indent=1, default=float), flush=True)
        print("sync against the RTK resection clock fit (frames of each camera, over its labels; ours minus the fit): "
              + "; ".join(f"{k} mean {v.get('sync_err_frames_mean', float('nan')):.3f} max {v.get('sync_err_frames_max', float('nan')):.3f}"
                          for k, v in ev["rtk_resection"].items()), flush=True)
    return pd.DataFrame(rows)


# ---------------------------------------------------------------- twins
TWINS = ["croatia", "newyork", "timesq", "aalshav", "branhot", "branpor", "rottpor", "texair", "lauwhav"]


ORACLE_NOTE = ("oracle inputs: tracks = true projections + 0.5 px noise, true association, sync = truth "
               "(beta +-0.1 s, alpha +-0.1 %), intrinsics = truth (f +-5 %, k +-0.05); static matches real (SIFT)")


def plane_note(rec: dict | None) -> str:
    """Short note on the ground-plane prior / focal probe of a variant (focal_search.plane_prior)."""
    if not rec:
        return ""
    if rec.get("applied"):
        return f"f {rec['change_rel']:+.0%} ({rec['sigma_rel']:.1%})"
    if rec.get("met") is False:
        return "not met"
    if "focal_observable" in rec:
        return "f observable" if rec["focal_observable"] else "f unobservable"
    return "n/a"


def sigma_note(sigmas: dict | None, key: str, scale: float = 1.0) -> float | None:
    """Largest marginal 1-sigma `key` over the cameras of a variant (sfm info["pose_sigmas"]), or None."""
    vals = [v[key] * scale for v in (sigmas or {}).values() if isinstance(v, dict) and key in v]
    return max(vals) if vals else None


def twins(results: Path, inputs: str = "workflow", variant_glob: str = "*") -> pd.DataFrame:
    rows = []
    for ds in TWINS:
        vdir = results / ds / "variants"
        rec_dir = results / ds / "reconstruction"
        recommended = io.read_json(rec_dir / "metrics.json").get("recommended") if (rec_dir / "metrics.json").is_file() else None
        for m_path in sorted(vdir.glob(f"{variant_glob}/metrics.json")):
            try:
                parse_variant(m_path.parent.name)
            except ValueError:
                continue  # not a variant directory of this layout
            m = io.read_json(m_path)
            g = m.get("ground_truth") or {}
            et = (m.get("e_traj") or {}).get("all", {})
            ec = (m.get("e_cp") or {}).get("all", {})
            rows.append({"dataset": ds, "inputs": inputs, "variant": m_path.parent.name, "rec": m_path.parent.name == recommended,
                         "status": m["status"], "reg": len(m.get("registered", [])),
                         "e_cp": ec.get("mean"), "e_traj_med": et.get("median"),
                         "rot_deg": g.get("rotation_error_deg"), "tdir_deg": g.get("translation_direction_error_deg"),
                         "focal_pct": g.get("focal_error_pct"), "sync_s": g.get("sync_error_s"),
                         "traj3d_pct": g.get("trajectory_3d_error_pct"), "static3d_pct": g.get("static_3d_error_pct"),
                         "dropped": len((m.get("reconstruction") or {}).get("objects_dropped") or []),
                         "plane": plane_note((m.get("reconstruction") or {}).get("plane_prior")),
                         "sig_tdir": sigma_note((m.get("reconstruction") or {}).get("pose_sigmas"), "translation_direction_deg"),
                         "sig_f_pct": sigma_note((m.get("reconstruction") or {}).get("pose_sigmas"), "focal_rel", 100.0),
                         "seconds": m.get("seconds"), "cpu_s": m.get("cpu_seconds"),
                         "reason": m.get("reason", "")[:60]})
    df = pd.DataFrame(rows)
    if not len(df):
        print("no twin results under", results, "- run the workflow first")
        return df
    ok = df.status == "ok"
    df["pass"] = ok & (df.rot_deg <= 0.5) & (df.tdir_deg <= 2) & (df.focal_pct <= 3) & (df.e_cp <= 2) & \
        (df.e_traj_med <= 1) & (df.traj3d_pct <= 1) & (df.cpu_s <= 60)
    return df


# ---------------------------------------------------------------- twins with oracle upstream
def oracle_inputs(twin_dir: Path, out: Path, seed: int = 0, f_rel: float = 0.05, dk: float = 0.05,
                  dbeta: float = 0.1, dalpha_rel: float = 1e-3, noise_px: float = 0.5) -> dict:
    """Stage outputs for a twin where tracking, sync and calibration are replaced by perturbed
    ground truth (stated, not hidden): tracks = true projected object centres + noise, every
    object associated, sync = truth with beta +- dbeta and alpha * (1 +- dalpha_rel),
    intrinsics = truth with f * (1 +- f_rel) and k +- dk. Static matches come from the real
    matching and verification modules (SIFT, MAGSAC++) on the twin's backgrounds."""
    from webcam3d import matching, verification
    from webcam3d.schemas import TRACKS

    rng = np.random.default_rng(seed)
    gt = io.read_gt_cameras(twin_dir / "ground_truth")
    names = sorted(gt)
    ref = names[0]
    vis = pd.read_parquet(twin_dir / "ground_truth" / "visibility.parquet")
    sync = {}
    for n in names:
        cam, fps, t0 = gt[n]
        I = cam.intrinsics
        io.write_json({"width": I.width, "height": I.height, "fps": fps}, out / "cams" / n / "camera.json")
        rec = {"status": "ok", "f": I.f * (1 + rng.choice([-1, 1]) * f_rel), "cx": I.width / 2, "cy": I.height / 2,
               "k": I.k + rng.choice([-1, 1]) * dk, "note": "oracle: ground truth perturbed"}
        io.write_json(rec, out / "cams" / n / "calib_single.json")
        v = vis[vis.camera == n]
        tr = pd.DataFrame({"track_id": v.object_id.astype(np.int64), "frame": v.frame.astype(np.int64),
                           "x": v.x + rng.normal(0, noise_px, len(v)), "y": v.y + rng.normal(0, noise_px, len(v)),
                           "w": 0.0, "h": 0.0, "score": 1.0})
        io.write_table(tr, out / "cams" / n / "tracks.parquet", TRACKS)
        a, b = 1.0 / fps, t0 - gt[ref][2]
        if n != ref:
            a *= 1 + rng.choice([-1, 1]) * dalpha_rel
            b += rng.choice([-1, 1]) * dbeta
        sync[n] = {"alpha": a, "beta": b}
    io.write_json({"reference": ref, "cameras": sync, "note": "oracle: ground truth perturbed"}, out / "sync.json")
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            pd_ = out / "pairs" / f"{a}__{b}"
            common = sorted(set(vis[vis.camera == a].object_id) & set(vis[vis.camera == b].object_id))
            io.write_json({"status": "ok", "associations": [[int(o), int(o)] for o in common]}, pd_ / "sync.json")
            ia, ib = twin_dir / f"background_{a}.png", twin_dir / f"background_{b}.png"
            if not (pd_ / "matches_sift.parquet").is_file():
                matching.main({"presets": ["sift"], "resolutions": [None], "dedup_px": 1.5}, ia, ib,
                              pd_ / "matches_sift.parquet", pd_ / "matches_sift.json")
            for est in ("ransac", "magsac"):
                verification.main({"threshold_px": 1.5}, est, pd_ / "matches_sift.parquet", ia, ib,
                                  pd_ / f"verified_sift_{est}.parquet", pd_ / f"verified_sift_{est}.json", None,
                                  out / "cams" / a / "calib_single.json", out / "cams" / b / "calib_single.json")
    return {"cameras": {n: {} for n in names}, "control_points": str(twin_dir / "control_points.csv"),
            "ground_truth": str(twin_dir / "ground_truth"), "reference": ref}


def reconstruct_variant(conf: dict, entry: dict, ds_dir: Path, variant: str, output: Path) -> Path:
    """A variant as the workflow's rule makes it (workflow/scripts/reconstruct_variant.py): the
    stage, then its ground-truth errors, then the variant directory."""
    from webcam3d.evaluation import reconstruction as evaluation
    from webcam3d.recon import main as recon

    problem, result, metrics = recon.reconstruct_variant(conf, entry, ds_dir, variant)
    metrics = evaluation.add_ground_truth(metrics, problem, result, evaluation.read_ground_truth(entry.get("ground_truth")))
    return recon.write_variant(output, problem, result, metrics)


def twins_oracle(twins_dir: Path, work: Path, names: list[str], settings: list[str], conf: dict | None = None,
                 tag: str = "single-magsac") -> pd.DataFrame:
    from webcam3d.recon import main as recon

    conf = {"matchers": ["sift"]} | (conf or {})
    for name in names:
        tdir = twins_dir / name
        if not (tdir / "ground_truth" / "visibility.parquet").is_file():
            print(f"{name}: twin not generated under {twins_dir}, skipped", flush=True)
            continue
        entry = oracle_inputs(tdir, work / name)
        for s in settings:
            t0 = time.perf_counter()
            reconstruct_variant(conf, entry, work / name, f"single-magsac-{s}", work / name / "variants" / f"{tag}-{s}")
            print(f"{name} {s}: {time.perf_counter() - t0:.1f} s", flush=True)
        recon.choose_recommended(sorted((work / name / "variants").glob(f"{tag}-*")), work / name / "reconstruction")
    print(ORACLE_NOTE)
    return twins(work, "oracle", f"{tag}-*")


def rerun(stage_results: Path, out: Path, names: list[str], variants: list[str] | None, twins_dir: Path) -> pd.DataFrame:
    """Every variant of every twin on existing stage outputs (tracks, matches, calibration,
    sync under stage_results/<twin>/, e.g. a finished main job's results/) with this
    checkout's reconstruction and its config/config.yaml; writes out/<twin>/variants/* and
    out/<twin>/reconstruction, then returns the twins table."""
    import yaml

    from webcam3d.recon import main as recon

    conf = yaml.safe_load((REPO / "config" / "config.yaml").read_text())["reconstruction"]
    for name in names:
        tw = twins_dir / name
        if not (stage_results / name).is_dir() or not (tw / "ground_truth").is_dir():
            print(f"{name}: no stage outputs under {stage_results} or no twin under {twins_dir}, skipped", flush=True)
            continue
        cams = sorted(p.name for p in (stage_results / name / "cams").iterdir())
        entry = {"cameras": {c: {} for c in cams}, "control_points": str(tw / "control_points.csv"),
                 "ground_truth": str(tw / "ground_truth"), "reference": cams[0]}
        for v in variants or conf["variants"]:
            t0 = time.perf_counter()
            reconstruct_variant(conf, entry, stage_results / name, v, out / name / "variants" / v)
            m = io.read_json(out / name / "variants" / v / "metrics.json")
            print(f"{name} {v}: {m['status']} in {time.perf_counter() - t0:.1f} s wall, {m.get('cpu_seconds', 0):.1f} s CPU "
                  f"{m.get('reason', '')[:100]}", flush=True)
        # in the order the workflow passes them (config order): without an ok variant the first unreliable one wins
        recon.choose_recommended([out / name / "variants" / v for v in variants or conf["variants"]],
                                 out / name / "reconstruction")
    return twins(out, "rerun")


def _metric_leaves(d, pre: str = ""):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from _metric_leaves(v, f"{pre}.{k}" if pre else str(k))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from _metric_leaves(v, f"{pre}[{i}]")
    else:
        yield pre, d


def compare(ref: Path, new: Path) -> pd.DataFrame:
    """Variant by variant, metrics.json of a run (new/<twin>/variants/<v>) against a reference
    run's (ref, e.g. the main job's results/): same status and reason, the largest relative
    difference of any numeric entry (timings left out) and where, the entries that differ
    otherwise, and the CPU seconds of both."""
    rows = []
    for m in sorted(new.glob("*/variants/*/metrics.json")):
        twin, v = m.parts[-4], m.parts[-2]
        r = ref / twin / "variants" / v / "metrics.json"
        if not r.exists():
            continue
        a, b = io.read_json(r), io.read_json(m)
        A, B = dict(_metric_leaves(a)), dict(_metric_leaves(b))
        worst, where, other = 0.0, "", []
        for k in sorted(set(A) | set(B)):
            if "seconds" in k:
                continue
            x, y = A.get(k), B.get(k)
            num = all(isinstance(z, (int, float)) and not isinstance(z, bool) for z in (x, y))
            if not num:
                if x != y and not (x is None and y is None):
                    other.append(k)
                continue
            if not (np.isfinite(x) and np.isfinite(y)):
                if not (x == y or (np.isnan(x) and np.isnan(y))):
                    other.append(k)
                continue
            d = abs(x - y) / max(abs(x), abs(y), 1e-12)
            if d > worst:
                worst, where = d, k
        rows.append({"dataset": twin, "variant": v, "status": a["status"], "status_new": b["status"],
                     "same_reason": a.get("reason") == b.get("reason"), "max_rel_diff": worst, "where": where,
                     "other_diffs": len(other), "first_other": other[0] if other else "",
                     "cpu_ref": a.get("cpu_seconds"), "cpu_new": b.get("cpu_seconds"),
                     "wall_ref": a.get("seconds"), "wall_new": b.get("seconds")})
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", nargs="?", default="all", choices=["twins", "oracle", "rerun", "drone", "compare", "all"])
    ap.add_argument("--twins-dir", default=str(REPO / "results" / "twins"))
    ap.add_argument("--work", default="/tmp/webcam3d_recon_oracle")
    ap.add_argument("--names", default=",".join(TWINS))
    ap.add_argument("--settings", default="SO,DO,SD_un,SD_sc")
    ap.add_argument("--conf", default="{}", help="JSON overrides of the reconstruction config")
    ap.add_argument("--tag", default="single-magsac", help="variant-name prefix of the oracle runs")
    ap.add_argument("--sync", default="gt", choices=["gt", "estimated"])
    ap.add_argument("--knot", type=float, default=0.2)
    ap.add_argument("--dataset", type=int, default=3, choices=[1, 2, 3], help="drone dataset")
    ap.add_argument("--priors", default="fixed,weak", help="drone: intrinsics held fixed and/or as a prior")
    ap.add_argument("--sync-conf", default="{}", help="drone --sync estimated: JSON overrides of SyncConf, or 'fast' "
                    "(DRONE_FAST_SYNC)")
    ap.add_argument("--jobs", type=int, default=1, help="drone --sync estimated: pairs synchronised in parallel")
    ap.add_argument("--results", default=str(REPO / "results"))
    ap.add_argument("--variants", default="", help="rerun: comma-separated variants (default: the config's)")
    ap.add_argument("-v", action="store_true")
    a = ap.parse_args()
    logging.basicConfig(level=logging.INFO if a.v else logging.WARNING, stream=sys.stderr)
    pd.set_option("display.width", 250)
    pd.set_option("display.max_columns", 30)
    if a.what == "compare":  # --results: the reference run, --work: the run to check
        df = compare(Path(a.results), Path(a.work))
        print(df.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
        if len(df):
            print(f"\n{len(df)} variants: status equal {int((df.status == df.status_new).sum())}, reason equal "
                  f"{int(df.same_reason.sum())}, largest relative difference {df.max_rel_diff.max():.3g}; CPU "
                  f"{df.cpu_ref.sum():.0f} s -> {df.cpu_new.sum():.0f} s, largest {df.cpu_ref.max():.1f} s -> "
                  f"{df.cpu_new.max():.1f} s")
        return
    if a.what in ("twins", "oracle", "rerun", "all"):
        if a.what == "rerun":
            df = rerun(Path(a.results), Path(a.work), a.names.split(","), [v for v in a.variants.split(",") if v],
                       Path(a.twins_dir))
        elif a.what == "oracle":
            df = twins_oracle(Path(a.twins_dir), Path(a.work), a.names.split(","), a.settings.split(","),
                              json.loads(a.conf), a.tag)
        else:
            df = twins(Path(a.results))
        if len(df):
            print(df.to_string(index=False, float_format=lambda v: f"{v:.3g}"))
            rec = df[df.rec]
            print(f"\nrecommended variants passing every check: {int(rec['pass'].sum())} / {len(rec)}")
            for ds, g in df[df.status == "ok"].groupby(["dataset", df.variant.str.rsplit("-", n=1).str[0]]):
                e = dict(zip(g.variant.str.rsplit("-", n=1).str[1], g.e_traj_med))
                if "SD_sc" in e and "SO" in e:
                    print(ds, "e_traj SD_sc <= SO:", e["SD_sc"] <= e["SO"])
    if a.what in ("drone", "all"):
        sc = DRONE_FAST_SYNC if a.sync_conf == "fast" else json.loads(a.sync_conf)
        df = drone(a.sync, a.knot, a.priors.split(","), json.loads(a.conf), a.dataset, sc, a.jobs)
        print(df.drop(columns=["detail", "focal"], errors="ignore").to_string(index=False))
        print(f"(sync: {'ground truth from dataset3/README.md' if a.sync == 'gt' else 'estimated'}; "
              "peer mvus: dataset3 0.19 m median in 22.5 min, dataset1 0.031 m in 56 s)")


if __name__ == "__main__":
    main()
