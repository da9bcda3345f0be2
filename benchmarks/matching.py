"""Matching and verification benchmark (issue 4).

    PYTHONPATH=src nice -n 10 python benchmarks/matching.py [twins|magsac|wildtrack|timing|memory|all]

Tables: (1) twins: tentative / verified / correct per matcher and estimator (paper Table 2
layout) with precision against the true epipolar geometry; (2) magsac_pairs: mean distance
of the hand-annotated correspondences to the epipolar lines, RANSAC vs MAGSAC++; (3)
WILDTRACK: correct verified matches (Sampson < 3 px against the given calibration) for all
21 pairs and which pairs the reliability check passes; (4) time per pair per matcher; (5)
peak memory of one learned match job on a 3840x2160 pair, with and without the working-
resolution cap (`memory`, not part of `all`).
"""

from __future__ import annotations

import argparse
import itertools
import os
import pickle
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from webcam3d import matching as mt
from webcam3d import verification as vf
from webcam3d.geometry import sampson_distance

REPO = Path(__file__).resolve().parents[1]
REAL = REPO.parent / "shared" / "data" / "real"  # ../shared/data/real beside the repository
CACHE = Path(os.environ.get("WEBCAM3D_BENCH_CACHE", REPO / ".cache" / "bench_matching"))  # git-ignored scratch


# ---------------------------------------------------------------- helpers
def _cached_features(key: str, img: np.ndarray, conf: mt.MatchConf) -> list[mt.Features]:
    CACHE.mkdir(parents=True, exist_ok=True)
    p = CACHE / f"{key}.pkl"
    if p.is_file():
        return pickle.loads(p.read_bytes())
    f = mt.extract(img, conf)
    p.write_bytes(pickle.dumps(f))
    return f


def _skew(t):
    return np.array([[0, -t[2], t[1]], [t[2], 0, -t[0]], [-t[1], t[0], 0]])


# ---------------------------------------------------------------- WILDTRACK
WT_CAMS = {"C1": "CVLab1", "C2": "CVLab2", "C3": "CVLab3", "C4": "CVLab4", "C5": "IDIAP1", "C6": "IDIAP2", "C7": "IDIAP3"}


def _xml_numbers(path: Path, tag: str) -> np.ndarray:
    node = ET.parse(path).getroot().find(tag)
    data = node.find("data") if node.find("data") is not None else node
    return np.array(data.text.split(), float)


def wildtrack_calib(root: Path) -> dict:
    out = {}
    for c, name in WT_CAMS.items():
        K = _xml_numbers(root / "intrinsic" / f"intr_{name}.xml", "camera_matrix").reshape(3, 3)
        d = _xml_numbers(root / "intrinsic" / f"intr_{name}.xml", "distortion_coefficients")
        rvec = _xml_numbers(root / "extrinsic" / f"extr_{name}.xml", "rvec")
        tvec = _xml_numbers(root / "extrinsic" / f"extr_{name}.xml", "tvec")
        out[c] = {"K": K, "dist": d, "R": cv2.Rodrigues(rvec)[0], "t": tvec}
    return out


def wt_undistort(x: np.ndarray, cal: dict) -> np.ndarray:
    """COLMAP-convention distorted px -> undistorted px (OpenCV model, same K)."""
    if len(x) == 0:
        return x.reshape(0, 2)
    u = cv2.undistortPoints((x - 0.5).reshape(-1, 1, 2), cal["K"], cal["dist"], P=cal["K"])
    return u.reshape(-1, 2)


def wt_fundamental(ca: dict, cb: dict) -> np.ndarray:
    R = cb["R"] @ ca["R"].T
    t = cb["t"] - R @ ca["t"]
    F = np.linalg.inv(cb["K"]).T @ _skew(t) @ R @ np.linalg.inv(ca["K"])
    return F / np.linalg.norm(F)


WT_MATCHERS = {
    "sift (baseline)": [mt.CONFS["sift"]],
    "aliked 1024 (baseline)": [mt.match_conf("aliked+lightglue", resolutions=(1024,), learned=mt.LearnedConf(
        detection_threshold=0.2, max_keypoints=-1, depth_confidence=0.95, width_confidence=0.99))],
    "sift-plus": [mt.CONFS["sift-plus"]],
    "sift-mutual (default)": [mt.CONFS["sift-mutual"]],
    "aliked full (default)": [mt.CONFS["aliked+lightglue"]],
    "aliked full + sift": [mt.CONFS["aliked+lightglue"], mt.CONFS["sift"]],
}
"""Matchers compared on WILDTRACK; a list pools its members (cached per member)."""


def _conf_id(conf: mt.MatchConf) -> str:
    import hashlib

    return hashlib.sha1(repr(conf).encode()).hexdigest()[:10]


def _feature_id(conf: mt.MatchConf) -> str:
    """Cache key of the features alone (matcher thresholds do not change them)."""
    import hashlib

    lc = conf.learned
    key = (conf.method, conf.resolutions, repr(conf.sift) if conf.method == "sift" else
           (lc.features, lc.aliked_model, lc.max_keypoints, lc.detection_threshold))
    return "f" + hashlib.sha1(repr(key).encode()).hexdigest()[:9]


def _match_all(name, confs, imgs, pairs):
    out = {}
    for conf in confs:
        cid = _conf_id(conf)
        feats = {}
        t0 = time.perf_counter()
        for c in sorted({c for p in pairs for c in p}):
            feats[c] = _cached_features(f"wt-{_feature_id(conf)}-{c}", imgs[c], conf)
        t_ext = time.perf_counter() - t0
        for a, b in pairs:
            t1 = time.perf_counter()
            p = CACHE / f"wt-{cid}-{a}-{b}.parquet"
            if p.is_file():
                m = pd.read_parquet(p)
            else:
                m = mt.match_features(feats[a], feats[b], conf)
                m.to_parquet(p)
            out.setdefault((a, b), []).append(m)
        print(f"  [{name}] extraction {t_ext:.0f} s (7 images, cached if 0), matching {time.perf_counter() - t1:.1f} s last pair", file=sys.stderr)
    return {p: mt.dedup(pd.concat(v, ignore_index=True), 1.5) for p, v in out.items()}


def bench_wildtrack(matchers: dict | None = None, verify_conf: vf.VerifyConf | None = None,
                    calib_modes=(False, True)) -> pd.DataFrame:
    """All 21 pairs per matcher; verification on raw pixels (calib False: the workflow without a
    calibration estimate) and on pixels undistorted with the given calibration (calib True:
    the workflow with a good calibration estimate). correct = Sampson < 3 px against the
    given calibration after cv2.undistortPoints. Truth for the reliability check: a pair is
    truly reliable when most of its verified matches are correct (precision >= 0.5)."""
    root = REAL / "wildtrack"
    cal = wildtrack_calib(root)
    imgs = {c: cv2.imread(str(root / "images_or" / f"{c}.jpg")) for c in WT_CAMS}
    pairs = list(itertools.combinations(sorted(WT_CAMS), 2))
    size = (1920, 1080)
    vconf = verify_conf or vf.VerifyConf(estimator="magsac", threshold_px=1.5)
    c7 = wildtrack_c7_check()["C7 re-posed"] if (CACHE / f"wt-{_conf_id(mt.CONFS['aliked+lightglue'])}-C1-C7.parquet").is_file() else None
    rows = []
    for name, confs in (matchers or WT_MATCHERS).items():
        ms = _match_all(name, confs, imgs, pairs)
        for a, b in pairs:
            m = ms[(a, b)]
            F_true = wt_fundamental(cal[a], cal[b])
            xa, xb = mt.matches_array(m)
            ua, ub = wt_undistort(xa, cal[a]), wt_undistort(xb, cal[b])
            d_all = sampson_distance(F_true, ua, ub) if len(m) else np.zeros(0)
            d_c7 = None
            if c7 is not None and "C7" in (a, b):
                fixed = {c: (c7 if c == "C7" else cal[c]) for c in (a, b)}
                d_c7 = sampson_distance(wt_fundamental(fixed[a], fixed[b]), ua, ub) if len(m) else np.zeros(0)
            for calib in calib_modes:
                v = vf.verify_points(ua, ub, size, size, vconf) if calib else vf.verify_points(xa, xb, size, size, vconf)
                d = d_all[v.inliers]
                corr = int(np.sum(d < 3.0))
                c = v.checks
                rows.append({"matcher": name, "calib": calib, "pair": f"{a}-{b}", "tentative": len(m),
                             "tent_correct": int(np.sum(d_all < 3)), "verified": v.n_inliers, "correct": corr,
                             "precision": corr / v.n_inliers if v.n_inliers else np.nan, "status": v.status,
                             "conf": v.confidence, "log10_nfa": c.get("log10_nfa"),
                             "hull": min(c.get("hull_fraction_a", 0), c.get("hull_fraction_b", 0)),
                             "cells": min(c.get("grid_cells_a", 0), c.get("grid_cells_b", 0)),
                             "stab": c.get("stability"), "boot_px": c.get("bootstrap_sampson_px"),
                             "boot_epi": c.get("bootstrap_epipole_deg"), "H_frac": c.get("homography_fraction"),
                             "est_inl": c.get("n_inliers_estimator"), "contested": c.get("contested_share"),
                             "f_status": v.f_status, "reason": v.reason,
                             # truth with C7's pose re-estimated (wildtrack_c7_check): the given one is wrong
                             "correct_c7fix": int(np.sum(d_c7[v.inliers] < 3.0)) if d_c7 is not None else corr})
    return pd.DataFrame(rows)


def wildtrack_triplet_check(conf: mt.MatchConf, cams=("C1", "C4", "C7")) -> dict:
    """Are the verified geometries of p-q, p-r and q-r mutually consistent? Chains matches
    p->q and p->r through the same keypoint of p (within 2 px) and measures the resulting
    q-r pairs against the independently estimated F_qr and against the given calibration.
    Uses the cached matches of `conf` (run the wildtrack section first)."""
    from scipy.spatial import cKDTree

    root = REAL / "wildtrack"
    cal = wildtrack_calib(root)
    p, q, r = cams
    size = (1920, 1080)

    def verified(a, b):
        m = pd.read_parquet(CACHE / f"wt-{_conf_id(conf)}-{a}-{b}.parquet")
        xa, xb = mt.matches_array(m)
        v = vf.verify_points(xa, xb, size, size, vf.VerifyConf())
        return xa[v.inliers], xb[v.inliers], v.F

    a_pq, b_pq, _ = verified(p, q)
    a_pr, b_pr, _ = verified(p, r)
    _, _, F_qr = verified(q, r)
    d, j = cKDTree(a_pr).query(a_pq, distance_upper_bound=2.0)
    ok = np.isfinite(d)
    xq, xr = b_pq[ok], b_pr[j[ok]]
    d_est = sampson_distance(F_qr, xq, xr)
    d_gt = sampson_distance(wt_fundamental(cal[q], cal[r]), wt_undistort(xq, cal[q]), wt_undistort(xr, cal[r]))
    shuffled = sampson_distance(F_qr, xq, xr[np.random.default_rng(0).permutation(len(xr))])
    return {"cameras": "-".join(cams), "triplets": int(ok.sum()), "median px, estimated F_qr": float(np.median(d_est)),
            "median px, given calibration": float(np.median(d_gt)), "median px, shuffled pairs": float(np.median(shuffled))}


def wildtrack_summary(df: pd.DataFrame, correct: str = "correct") -> pd.DataFrame:
    """Per matcher and verification frame. correct: the column that counts correct matches
    ("correct": given calibration; "correct_c7fix": C7's pose re-estimated)."""
    rows = []
    for (name, calib), g in df.groupby(["matcher", "calib"], sort=False):
        prec = g[correct] / g["verified"].where(g["verified"] > 0)
        truly = prec.fillna(0) >= 0.5
        ok = g["status"] == "ok"
        rows.append({"matcher": name, "verify on": "undistorted (given K, dist)" if calib else "raw pixels",
                     "pairs >= 30 correct": int((g[correct] >= 30).sum()),
                     "which": " ".join(g.loc[g[correct] >= 30, "pair"]),
                     "status ok": int(ok.sum()), "ok but wrong (prec < 0.5)": int((ok & ~truly).sum()),
                     "wrong passed": " ".join(g.loc[ok & ~truly, "pair"]),
                     "correct & reliable missed": int((~ok & truly & (g[correct] >= 30)).sum()),
                     "F degenerate (ok pairs)": int((ok & (g["f_status"] == "degenerate")).sum())})
    return pd.DataFrame(rows)


def _ground_points(c: dict, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distorted px [N x 2] of a WILDTRACK camera (calibration dict) -> their rays' points on
    the ground plane z = 0 (world cm) and the ray parameter (> 0: in front)."""
    u = wt_undistort(x, c) - 0.5
    d = (c["R"].T @ np.linalg.inv(c["K"]) @ np.column_stack([u, np.ones(len(u))]).T).T
    C = -c["R"].T @ c["t"]
    s = -C[2] / d[:, 2]
    return C + s[:, None] * d, s


def wildtrack_c7_check(conf: mt.MatchConf | None = None) -> dict:
    """Is C7's given calibration (IDIAP3) what is wrong? With the trusted given calibration of
    C1 (C1-C4: 870 matches agree with it), back-project the C1-C7 verified matches that lie
    on one homography (the ground) onto z = 0, solve C7's pose from them by PnP with C7's
    given intrinsics, then test that pose on matches it was NOT estimated from: all C1-C7
    verified matches and the independent C4-C7 matches. Control: the same procedure
    recovers C4's given pose from C1-C4. Returns the figures and the re-posed C7 (a
    calibration dict usable by wt_fundamental)."""
    conf = conf or mt.CONFS["aliked+lightglue"]
    root = REAL / "wildtrack"
    cal = wildtrack_calib(root)
    size = (1920, 1080)

    def verified(a, b):
        m = pd.read_parquet(CACHE / f"wt-{_conf_id(conf)}-{a}-{b}.parquet")
        xa, xb = mt.matches_array(m)
        v = vf.verify_points(xa, xb, size, size, vf.VerifyConf())
        return xa[v.inliers], xb[v.inliers]

    def agree(ca, cb, xa, xb):
        d = sampson_distance(wt_fundamental(ca, cb), wt_undistort(xa, ca), wt_undistort(xb, cb))
        return float(np.median(d)), float(np.mean(d < 3.0))

    out, reposed = {}, {}
    for ref, tgt in (("C1", "C4"), ("C1", "C7")):
        xa, xb = verified(ref, tgt)
        cv2.setRNGSeed(0)
        _, hm = cv2.findHomography(xa, xb, cv2.USAC_MAGSAC, 4.0)
        hm = hm.ravel().astype(bool)
        Xg, s = _ground_points(cal[ref], xa[hm])
        Xg, xg = Xg[s > 0], xb[hm][s > 0] - 0.5
        K, dist = cal[tgt]["K"], cal[tgt]["dist"]
        _, rv, tv, inl = cv2.solvePnPRansac(Xg, xg, K, dist, reprojectionError=4.0, iterationsCount=20000,
                                            confidence=0.9999)
        inl = inl.ravel()
        rv, tv = cv2.solvePnPRefineLM(Xg[inl], xg[inl], K, dist, rv, tv)
        R, t = cv2.Rodrigues(rv)[0], tv.ravel()
        e = np.linalg.norm(cv2.projectPoints(Xg[inl], rv, t, K, dist)[0].reshape(-1, 2) - xg[inl], axis=1)
        new = {**cal[tgt], "R": R, "t": t}
        reposed[tgt] = new
        ang = np.degrees(np.arccos(np.clip((np.trace(R @ cal[tgt]["R"].T) - 1) / 2, -1, 1)))
        dc = np.linalg.norm(-R.T @ t + cal[tgt]["R"].T @ cal[tgt]["t"])
        out[f"{ref}-{tgt}"] = {
            "verified": len(xa), "ground points (PnP inliers)": f"{int(hm.sum())} ({len(inl)})",
            "PnP reprojection median px": round(float(np.median(e)), 2),
            "re-posed vs given: rotation deg": round(float(ang), 2), "centre cm": round(float(dc), 0),
            "all verified vs given calib: median px, frac < 3 px": tuple(round(x, 2) for x in agree(cal[ref], cal[tgt], xa, xb)),
            "all verified vs re-posed: median px, frac < 3 px": tuple(round(x, 2) for x in agree(cal[ref], new, xa, xb)),
        }
    xa, xb = verified("C4", "C7")
    out["C4-C7 (independent of the re-posing)"] = {
        "verified": len(xa),
        "vs given calib: median px, frac < 3 px": tuple(round(x, 2) for x in agree(cal["C4"], cal["C7"], xa, xb)),
        "vs C7 re-posed from C1-C7: median px, frac < 3 px": tuple(round(x, 2) for x in agree(cal["C4"], reposed["C7"], xa, xb)),
    }
    out["C7 re-posed"] = reposed["C7"]
    return out

# ---------------------------------------------------------------- twins
TWINS = ["croatia", "newyork", "timesq", "aalshav", "branhot", "branpor", "rottpor", "texair", "lauwhav"]


def _twin_background(twin_dir: Path, twin: str, cam: str) -> Path:
    wf = twin_dir.parent.parent / twin / "cams" / cam / "background.png"
    return wf if wf.is_file() else twin_dir / f"background_{cam}.png"


def _twin_matches(twin_dir: Path, twin: str, a: str, b: str, mname: str, confs: list[mt.MatchConf], presets: list[str],
                  img_a: np.ndarray, img_b: np.ndarray, matches_from: list[Path]) -> tuple[pd.DataFrame, float, str]:
    """Tentative matches of a twin pair: the benchmark cache, else a workflow output under one
    of `matches_from` (results/<twin>/pairs/<a>__<b>/matches_<mname>.parquet) made by the same
    presets at the same resolutions on one frame pair, else computed (and cached).
    Returns (matches, seconds to compute (nan when read), source)."""
    key = CACHE / f"twinm-{twin}-{a}-{b}-{'+'.join(_conf_id(c) for c in confs)}.parquet"
    if key.is_file():
        return pd.read_parquet(key), np.nan, "cache"
    for root in matches_from:
        pdir = root / twin / "pairs" / f"{a}__{b}"
        info = pdir / f"matches_{mname}.json"
        if info.is_file():
            import json

            rec = json.loads(info.read_text())
            same = rec.get("presets") == presets and rec.get("n_frame_pairs") == 1 and all(
                tuple(pt.get("resolutions")) == c.resolutions for pt, c in zip(rec.get("parts", []), confs))
            if same:
                m = pd.read_parquet(pdir / f"matches_{mname}.parquet")
                CACHE.mkdir(parents=True, exist_ok=True)
                m.to_parquet(key)
                return m, float(rec.get("seconds", np.nan)), f"workflow {pdir}"
    t0 = time.perf_counter()
    m, _ = mt.match_pooled([img_a], [img_b], confs)
    sec = time.perf_counter() - t0
    CACHE.mkdir(parents=True, exist_ok=True)
    m.to_parquet(key)
    return m, sec, "computed"


def bench_twins(twins_dirs: list[Path], sift_presets=("sift-mutual",), learned_presets=("aliked+lightglue",),
                vconf: dict | None = None, use_true_calibration: bool = False,
                matches_from: list[Path] | None = None) -> pd.DataFrame:
    """Paper Table 2 layout per twin: tentative, verified and correct (Sampson < 2 px with the
    true cameras, after undistorting with the TRUE intrinsics) per matcher and estimator,
    with the reliability status and the F-degeneracy flag. Verification runs on raw pixels
    (no calibration estimate, as in the workflow unless both single views are ok) unless
    use_true_calibration. Tentative matches are cached (see _twin_matches); verification is
    always recomputed with the current code."""
    from webcam3d import io
    from webcam3d.camera import fundamental_from_cameras

    matchers = {"sift": list(sift_presets), "learned": list(learned_presets)}
    rows = []
    for twin in TWINS:
        found = [t / twin for t in twins_dirs if (t / twin / "manifest.json").is_file()]
        if not found:
            print(f"  twin {twin}: not (yet) generated under {twins_dirs}, skipped", file=sys.stderr)
            continue
        d = found[0]
        gt = io.read_gt_cameras(d / "ground_truth")
        names = sorted(gt)
        for a, b in itertools.combinations(names, 2):
            ca, cb = gt[a][0], gt[b][0]
            # the workflow's background (median of sampled video frames) when it exists, else
            # the twin's rendered static background
            img_a, img_b = (io.read_image(_twin_background(d, twin, c)) for c in (a, b))
            F_true = fundamental_from_cameras(ca, cb)
            size_a, size_b = (img_a.shape[1], img_a.shape[0]), (img_b.shape[1], img_b.shape[0])
            row = {"twin": twin, "pair": f"{a}-{b}"}
            for mname, presets in matchers.items():
                confs = mt.confs_from_dict({"presets": presets})
                m, sec, src = _twin_matches(d, twin, a, b, mname, confs, presets, img_a, img_b,
                                            list(matches_from or []))
                row[f"{mname} s"] = sec
                row[f"{mname} tent"] = len(m)
                for est in ("ransac", "magsac"):
                    conf = vf.conf_from_dict(vconf, est)
                    intr = (ca.intrinsics, cb.intrinsics) if use_true_calibration else (None, None)
                    ver, rec = vf.verify_matches(m, size_a, size_b, conf, *intr)
                    ya, yb = mt.matches_array(ver)
                    dist = sampson_distance(F_true, ca.intrinsics.undistort_pixels(ya), cb.intrinsics.undistort_pixels(yb))
                    corr = int(np.sum(dist < 2.0))
                    row[f"{mname} {est} ver"] = len(ver)
                    row[f"{mname} {est} corr"] = corr
                    row[f"{mname} {est} prec"] = corr / len(ver) if len(ver) else np.nan
                    row[f"{mname} {est} status"] = rec["status"]
                    row[f"{mname} {est} F"] = rec["f_status"]
                print(f"  twin {twin} {a}-{b} {mname}: {len(m)} tentative ({src})", file=sys.stderr)
            rows.append(row)
    return pd.DataFrame(rows)


def twins_verdict(df: pd.DataFrame) -> list[str]:
    if df.empty:
        return ["no twins available"]
    out = []
    for mname in ("sift", "learned"):
        prec, st = df[f"{mname} magsac prec"], df[f"{mname} magsac status"]
        has = prec.notna()
        met = prec.ge(0.95)
        passed_low = has & ~met & (st == "ok")
        out.append(f"MAGSAC++ precision >= 95 % ({mname}): {int(met.sum())} of {int(has.sum())} twins with verified matches "
                   f"(below: {' '.join(f'{t} {p * 100:.0f} % ({s})' for t, p, s in zip(df.twin[has & ~met], prec[has & ~met], st[has & ~met])) or 'none'}); "
                   f"below 95 % but passed as ok: {' '.join(df.twin[passed_low]) or 'none'}")
    ls = (df["learned magsac corr"] >= df["sift magsac corr"]).sum()
    out.append(f"learned >= SIFT correct verified (MAGSAC++): {ls} of {len(df)} twins (target >= 7 of 9)")
    for mname in ("sift", "learned"):
        mr = (df[f"{mname} magsac corr"] >= df[f"{mname} ransac corr"]).sum()
        out.append(f"MAGSAC++ >= RANSAC correct inliers ({mname}): {mr} of {len(df)} twins (target >= 7 of 9)")
    return out


# ---------------------------------------------------------------- magsac_pairs
def epipolar_line_distance(F: np.ndarray, xa: np.ndarray, xb: np.ndarray) -> np.ndarray:
    """Symmetric point-to-epipolar-line distance (px): mean of d(xb, F xa) and d(xa, F^T xb)."""
    ha, hb = np.column_stack([xa, np.ones(len(xa))]), np.column_stack([xb, np.ones(len(xb))])
    la, lb = hb @ F, ha @ F.T  # lines in a, in b
    num = np.abs(np.sum(hb * lb, axis=1))
    return 0.5 * (num / np.hypot(lb[:, 0], lb[:, 1]) + num / np.hypot(la[:, 0], la[:, 1]))


def bench_magsac(thresholds=(1.5, 3.0)) -> pd.DataFrame:
    """RANSAC vs MAGSAC++ on the tentative matches given with each pair (label-0 rows only: the
    label-1 rows are the annotated validation points themselves and are held out)."""
    import scipy.io as sio

    d = REAL / "magsac_pairs" / "data" / "fundamental_matrix"
    rows = []
    for name in ["castle", "kampa", "plant", "shout", "wall"]:
        val = sio.loadmat(d / f"{name}_vpts.mat")["validation"]
        P = val["pts"][0, 0]
        va, vb = P[:2].T, P[3:5].T
        pts = np.loadtxt(d / f"{name}_pts.txt")
        tent = pts[pts[:, 6] == 0]
        img = cv2.imread(str(next(d.glob(f"{name}A.*"))))
        imgb = cv2.imread(str(next(d.glob(f"{name}B.*"))))
        sa, sb = (img.shape[1], img.shape[0]), (imgb.shape[1], imgb.shape[0])
        F_ref = np.loadtxt(d / f"{name}_model.txt").T  # stored as x_a^T F x_b = 0
        row = {"pair": name, "tentative": len(tent), "annotated": len(va),
               "reference F": epipolar_line_distance(F_ref, va, vb).mean()}
        for th in thresholds:
            for est in ("ransac", "magsac"):
                errs, inl, stat, fst = [], [], [], []
                for seed in range(5):  # mean over seeds: both estimators are randomised
                    v = vf.verify_points(tent[:, :2], tent[:, 3:5], sa, sb, vf.VerifyConf(estimator=est, threshold_px=th, seed=seed))
                    errs.append(epipolar_line_distance(v.F, va, vb).mean() if v.F is not None else np.nan)
                    inl.append(v.n_inliers)
                    stat.append(v.status)
                    fst.append(v.f_status)
                row[f"{est}@{th} err"] = float(np.nanmean(errs))
                row[f"{est}@{th} inl"] = float(np.mean(inl))
                row[f"{est}@{th} ok"] = f"{stat.count('ok')}/5"
                row[f"{est}@{th} F ok"] = f"{fst.count('ok')}/5"  # f_status: F determined
        rows.append(row)
    df = pd.DataFrame(rows)
    mean = {"pair": "mean"} | {c: df[c].mean() for c in df.columns if c != "pair" and df[c].dtype.kind == "f"}
    return pd.concat([df, pd.DataFrame([mean])], ignore_index=True)


# ---------------------------------------------------------------- timing
def bench_timing(repeats: int = 1) -> pd.DataFrame:
    """Seconds per pair (extraction of both images + matching; models loaded beforehand) on a
    1280x720 pair (WILDTRACK C1, C4 resized), per matcher preset at its working resolution.
    Threads: torch/OpenCV get 2 (the cores given); the machine is shared, see the load column."""
    root = REAL / "wildtrack" / "images_or"
    a, b = (cv2.resize(cv2.imread(str(root / f"{c}.jpg")), (1280, 720), interpolation=cv2.INTER_AREA) for c in ("C1", "C4"))
    cv2.setNumThreads(2)
    rows = []
    for name in ["sift", "sift-mutual", "aliked+lightglue", "aliked+lightglue-1024"]:
        conf = mt.match_conf(name, threads=2)
        mt.match_images(a[:64, :64], b[:64, :64], conf) if conf.method == "learned" else None  # load models
        ts, cpu, n = [], [], 0
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            m, info = mt.match_images(a, b, conf)
            ts.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
            n = len(m)
        rows.append({"matcher": name, "resolutions": str(conf.resolutions), "matches": n, "wall s (min)": min(ts),
                     "wall s (max)": max(ts), "cpu s (both threads)": min(cpu), "load1": os.getloadavg()[0]})
    return pd.DataFrame(rows)


# ---------------------------------------------------------------- peak memory
_PEAK_CHILD = """
import resource, sys, time
from webcam3d import matching
t0 = time.perf_counter()
matching.main({"presets": [sys.argv[1]], "max_long_side": None if sys.argv[2] == "none" else int(sys.argv[2])},
              sys.argv[3], sys.argv[4], sys.argv[5] + ".parquet", sys.argv[5] + ".json")
print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss, time.perf_counter() - t0)
"""


def bench_memory(size=(3840, 2160), caps=(1920, None), presets=("aliked+lightglue", "sift-mutual")) -> pd.DataFrame:
    """Peak resident memory of one tentative-matching job (webcam3d.matching.main, as the
    match_pair rule runs it, each in a fresh process) on WILDTRACK C1, C4 resized to `size`,
    per preset and working-resolution cap (None = no cap)."""
    import json
    import subprocess

    CACHE.mkdir(parents=True, exist_ok=True)
    root = REAL / "wildtrack" / "images_or"
    imgs = []
    for c in ("C1", "C4"):
        out = CACHE / f"{c}_{size[0]}x{size[1]}.png"
        cv2.imwrite(str(out), cv2.resize(cv2.imread(str(root / f"{c}.jpg")), size, interpolation=cv2.INTER_CUBIC))
        imgs.append(str(out))
    env = os.environ | {"PYTHONPATH": str(REPO / "src")}
    rows = []
    for preset in presets:
        for cap in caps:
            stem = CACHE / f"mem_{preset}_{cap}"
            proc = subprocess.run([sys.executable, "-c", _PEAK_CHILD, preset, str(cap).lower(), *imgs, str(stem)],
                                  env=env, capture_output=True, text=True, check=True)
            kb, wall = proc.stdout.split()[-2:]
            info = json.loads(Path(f"{stem}.json").read_text())
            rows.append({"preset": preset, "image": f"{size[0]}x{size[1]}", "max_long_side": cap,
                         "working scale": info["parts"][0]["scales_a"][0], "matches": info["n_matches"],
                         "peak RSS (MB)": int(kb) / 1024, "wall s": float(wall)})
    return pd.DataFrame(rows)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("what", nargs="?", default="all",
                    choices=["twins", "magsac", "wildtrack", "c7", "timing", "memory", "all"])
    ap.add_argument("--twins-dir", action="append", help="folder(s) with twins (first holding a twin wins); "
                    "default results/twins")
    ap.add_argument("--true-calib", action="store_true", help="verify twins on pixels undistorted with the true intrinsics")
    ap.add_argument("--matches-from", action="append", help="results folder(s) of a workflow run whose tentative twin "
                    "matches (same presets) are reused instead of recomputed, e.g. /work/main/results")
    ap.add_argument("--sift-preset", action="append", help="SIFT presets pooled for the twins (default sift-mutual)")
    args = ap.parse_args()
    pd.set_option("display.width", 250, "display.max_rows", 500, "display.max_columns", 30, "display.max_colwidth", 70)
    if args.what in ("wildtrack", "all"):
        df = bench_wildtrack()
        df.to_csv(CACHE / "wildtrack.csv", index=False)
        print("\n## WILDTRACK, 21 pairs, MAGSAC++ 1.5 px: correct = Sampson < 3 px (given calibration)")
        print(df.drop(columns=["reason"]).round(3).to_string(index=False))
        print("truth: the given calibration")
        print(wildtrack_summary(df).to_string(index=False))
        print("truth: the given calibration with C7's pose re-estimated (wildtrack_c7_check)")
        print(wildtrack_summary(df, "correct_c7fix").to_string(index=False))
        print("\n## is C7's given calibration wrong? (C7 re-posed from C1-C7 ground matches, tested on C4-C7)")
        for k, v in wildtrack_c7_check().items():
            if k != "C7 re-posed":
                print(f"  {k}: {v}")
        print("\n## three-view consistency of the C7 pairs (chained through C1's keypoints)")
        print(wildtrack_triplet_check(mt.CONFS["aliked+lightglue"]))
    if args.what == "c7":
        for k, v in wildtrack_c7_check().items():
            if k != "C7 re-posed":
                print(f"  {k}: {v}")
    if args.what in ("twins", "all"):
        df = bench_twins([Path(t) for t in (args.twins_dir or [REPO / "results" / "twins"])],
                         sift_presets=tuple(args.sift_preset or ["sift-mutual"]),
                         use_true_calibration=args.true_calib, matches_from=[Path(p) for p in args.matches_from or []])
        df.to_csv(CACHE / "twins.csv", index=False)
        print("\n## twins: tentative / verified / correct (Sampson < 2 px, true cameras)")
        print(df.round(3).to_string(index=False))
        print("\n".join(twins_verdict(df)))
    if args.what in ("timing", "all"):
        print("\n## time per 1280x720 pair (2 threads, shared machine: load1 = 1-min load average)")
        print(bench_timing().round(2).to_string(index=False))
    if args.what == "memory":
        print("\n## peak memory of one matching job on a 3840x2160 pair (fresh process each)")
        print(bench_memory().round(2).to_string(index=False))
    if args.what in ("magsac", "all"):
        print("\n## magsac_pairs: mean epipolar distance (px) of the annotated correspondences")
        print(bench_magsac().round(2).to_string(index=False))


if __name__ == "__main__":
    main()
