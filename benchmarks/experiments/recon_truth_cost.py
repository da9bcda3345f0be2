"""Is the ground truth a minimum of the reconstruction cost, and how does its cost compare with
the reconstruction's? (issue 7, branhot: adding correct, well-synchronised trajectories to the
static matches makes the poses much worse.) Ground truth is used to diagnose only.

For one variant it reconstructs as the pipeline does (W), then builds the state at the true
cameras (gauge of W: anchor camera at the identity, unit distance to the second; structure
triangulated at the true cameras, splines fitted and refined with the cameras held) and
compares data costs over the observations that are inliers in both, per kind (static /
dynamic) and per object; then runs the final BA rounds from the truth and from the
static-only (SO) reconstruction and reports where they end.

    PYTHONPATH=src python benchmarks/experiments/recon_truth_cost.py --twin branhot --variant single-ransac-SD_sc
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from webcam3d.camera import Pose
from webcam3d.evaluation.reconstruction import gt_errors
from webcam3d.recon import sfm
from webcam3d.recon.ba import optimise, residuals
from webcam3d.recon.metrics import e_cp
from webcam3d.recon.problem import State

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "benchmarks"))
from recon_diagnose import load_twin_variant  # noqa: E402


def huber(e: np.ndarray, k: float = 2.0) -> np.ndarray:
    return np.where(e <= k, 0.5 * e**2, k * (e - 0.5 * k))


def truth_state(problem, gt, anchor: int, second: int, sync: str) -> State:
    """The true cameras in the gauge (anchor at the identity, |centre of second| = 1)."""
    names = problem.names
    g0 = gt["cameras"][names[anchor]][0].pose
    C = {c: gt["cameras"][names[c]][0].pose for c in range(len(names))}
    scale = 1.0 / np.linalg.norm(C[second].centre - g0.centre)
    poses, intr, syn = {}, {}, {}
    t0_ref = gt["cameras"][names[problem.ref]][2]
    for c, P in C.items():
        R = P.R @ g0.R.T
        t = (P.t - R @ g0.t) * scale
        poses[c] = Pose(R, t)
        intr[c] = np.array(gt["cameras"][names[c]][0].intrinsics.params, float)
        if sync == "true":
            _, fps, t0 = gt["cameras"][names[c]]
            syn[c] = (1.0 / fps, t0 - t0_ref)
        else:
            syn[c] = (problem.cams[c].alpha, problem.cams[c].beta)
    return State(poses=poses, intr=intr, sync=syn, static_inlier=np.ones(len(problem.static), bool),
                 dynamic_inlier=np.ones(len(problem.dynamic), bool))


def with_structure(problem, st: State, opts, gauge) -> State:
    """Triangulate static points and trajectories at st's cameras and refine the splines with
    the cameras held (the static DLT points of two views are close to optimal)."""
    tracks = sfm.Tracks2D(problem, opts.interp_max_gap_s)
    st.points, st.splines, st.spline_object = {}, {}, {}
    sfm.triangulate_static(problem, st, opts.outlier_px * 2, only_new=False)
    samples = sfm.triangulate_trajectories(problem, st, tracks, opts, opts.outlier_px * 2)
    st.splines, st.spline_object = sfm.fit_trajectory_splines(samples, opts, sfm.scene_scale(st))
    if st.splines:
        bo = opts.ba(use_static=False, use_dynamic=True, optimise_sync=False, fix_cameras=True,
                     motion_sigma=opts.motion_sigma_rel * sfm.scene_scale(st))
        st, _ = optimise(problem, st, replace(bo, max_iterations=30), gauge)
    return st


def costs(problem, st: State, keep_s: np.ndarray, keep_d: np.ndarray) -> dict:
    es, ed = residuals(problem, st)
    ks, kd = keep_s & np.isfinite(es), keep_d & np.isfinite(ed)
    return {"static_n": int(ks.sum()), "static_cost": float(huber(es[ks]).sum()),
            "static_median_px": float(np.median(es[ks])) if ks.any() else np.nan,
            "dynamic_n": int(kd.sum()), "dynamic_cost": float(huber(ed[kd]).sum()),
            "dynamic_median_px": float(np.median(ed[kd])) if kd.any() else np.nan,
            "_es": es, "_ed": ed}


def describe(tag, problem, st, gt, cp) -> str:
    g = gt_errors(problem, st, gt["cameras"])
    e = e_cp(problem, st, cp)["all"]["mean"] if cp is not None else np.nan
    foc = {problem.names[c]: round(float(st.intr[c][0]), 1) for c in sorted(st.intr) if c in st.poses}
    sy = {problem.names[c]: round(float(st.sync[c][1]), 4) for c in sorted(st.sync) if c != problem.ref}
    return (f"{tag}: rotation {g['rotation_error_deg']:.2f} deg, tdir {g['translation_direction_error_deg']:.2f} deg, "
            f"focal {g['focal_error_pct']:.1f} % {foc}, beta {sy}, e_cp {e:.2f} px")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--twin", default="branhot")
    ap.add_argument("--variant", default="single-ransac-SD_sc")
    ap.add_argument("--results", type=Path, default=REPO / "results")
    ap.add_argument("--twins-dir", type=Path, default=REPO / "results" / "twins")
    ap.add_argument("--skip", default="", help="comma list of steps to skip: so,free")
    a = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    skip = set(a.skip.split(","))
    problem, opts, gt, cp = load_twin_variant(a.results, a.twins_dir, a.twin, a.variant)
    print(f"{a.twin} {a.variant}: {len(problem.static)} static, {len(problem.dynamic)} dynamic observations; "
          f"calibration focals {[round(c.intrinsics.f, 1) for c in problem.cams]}")
    t0 = time.process_time()
    res = sfm.reconstruct(problem, opts)
    W = res.state
    a_, b_ = (problem.names.index(n) for n in res.info["initial_pair"])
    gauge = (a_, b_, 1.0)
    print(describe(f"  pipeline W ({time.process_time() - t0:.0f} s CPU)", problem, W, gt, cp))
    print(f"    {res.info.get('ambiguous') or res.info.get('ambiguity_resolved')}")
    keep_s = W.static_inlier.copy()
    keep_d = W.dynamic_inlier.copy()
    cw = costs(problem, W, keep_s, keep_d)
    rows = [("W (pipeline)", cw)]
    for sync in ("estimated", "true"):
        T = with_structure(problem, truth_state(problem, gt, a_, b_, sync), opts, gauge)
        rows.append((f"truth, {sync} sync", costs(problem, T, keep_s, keep_d)))
        if sync == "estimated":
            T_est = T
    print("  data cost (Huber, k = 2 px, sigma 1 px) over the observations that are inliers of W:")
    for tag, c in rows:
        print(f"    {tag:22s} static {c['static_cost']:9.1f} (n {c['static_n']}, median {c['static_median_px']:.3f} px)"
              f"  dynamic {c['dynamic_cost']:9.1f} (n {c['dynamic_n']}, median {c['dynamic_median_px']:.3f} px)"
              f"  total {c['static_cost'] + c['dynamic_cost']:9.1f}")
    # per object: dynamic residual at the truth (a bias of the 2D tracks shows as a large median)
    ed = rows[1][1]["_ed"]
    dyn = problem.dynamic
    print("  per object at the truth (estimated sync): median / p90 px, mean residual vector per camera")
    for obj in np.unique(dyn.object_id):
        m = (dyn.object_id == obj) & keep_d & np.isfinite(ed)
        if m.sum() < 20:
            continue
        mw = (dyn.object_id == obj) & keep_d & np.isfinite(cw["_ed"])
        print(f"    object {int(obj):3d}: n {int(m.sum()):5d} truth {np.median(ed[m]):.2f} / {np.percentile(ed[m], 90):.2f} px;"
              f" W {np.median(cw['_ed'][mw]):.2f} px" if mw.any() else "")
    if "free" not in skip:
        t1 = time.process_time()
        infos: list = []
        Tf = sfm._ba_rounds(problem, T_est, opts, gauge, opts.ba_rounds, infos, final=True)
        print(describe(f"  final BA from the truth ({time.process_time() - t1:.0f} s CPU)", problem, Tf, gt, cp))
        cf = costs(problem, Tf, keep_s, keep_d)
        print(f"    cost static {cf['static_cost']:.1f} dynamic {cf['dynamic_cost']:.1f} total "
              f"{cf['static_cost'] + cf['dynamic_cost']:.1f}; BA error {infos[-1]['error_after']:.1f} "
              f"(W's last {res.info['ba'][-1]['error_after']:.1f})")
    if "so" not in skip and setting != "SO":
        t1 = time.process_time()
        so = sfm.reconstruct(problem, replace(opts, setting="SO", plane_prior=False))
        S = so.state
        print(describe(f"  SO reconstruction ({time.process_time() - t1:.0f} s CPU)", problem, S, gt, cp))
        S2 = State(poses=dict(S.poses), intr={k: v.copy() for k, v in S.intr.items()}, sync={c: (cc.alpha, cc.beta) for c, cc in enumerate(problem.cams)},
                   static_inlier=np.ones(len(problem.static), bool), dynamic_inlier=np.ones(len(problem.dynamic), bool))
        S2 = with_structure(problem, S2, opts, gauge)
        cs = costs(problem, S2, keep_s, keep_d)
        print(f"    at SO's cameras: cost static {cs['static_cost']:.1f} dynamic {cs['dynamic_cost']:.1f} (median "
              f"{cs['dynamic_median_px']:.3f} px)")
        infos = []
        S3 = sfm._ba_rounds(problem, S2, opts, gauge, opts.ba_rounds, infos, final=True)
        print(describe(f"  final {setting} BA from SO", problem, S3, gt, cp))
        c3 = costs(problem, S3, keep_s, keep_d)
        print(f"    cost static {c3['static_cost']:.1f} dynamic {c3['dynamic_cost']:.1f}; BA error {infos[-1]['error_after']:.1f}")


if __name__ == "__main__":
    main()
