"""Diagnosis of a twin whose reconstruction fails its control-point sanity check although its
matches are correct (issue 7, rottpor): does the reconstruction fit the matches as well as the
truth does, where do the matches and the control points lie in the images, and does the
truth's focal as the initial value help? Ground truth is used to diagnose only.

    PYTHONPATH=src python benchmarks/experiments/recon_diagnose.py --twin rottpor [--variant single-magsac-SO]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import numpy as np
import yaml

from webcam3d import io
from webcam3d.camera import Camera, Intrinsics, fundamental_from_cameras
from webcam3d.evaluation import reconstruction as gt_eval
from webcam3d.geometry import sampson_distance
from webcam3d.recon import main as rm
from webcam3d.recon import metrics as ev
from webcam3d.recon import sfm
from webcam3d.recon.inputs import load_problem

REPO = Path(__file__).resolve().parents[2]


def load_twin_variant(results: Path, twins_dir: Path, twin: str, variant: str):
    """A workflow variant's reconstruction problem on a finished job's stage outputs, with
    this checkout's config/config.yaml: (problem, options, ground truth, control points or None)."""
    conf = yaml.safe_load((REPO / "config" / "config.yaml").read_text())["reconstruction"]
    init, est, setting = rm.parse_variant(variant)
    ds, tw = results / twin, twins_dir / twin
    cams = sorted(p.name for p in (ds / "cams").iterdir())
    meta = {c: io.read_json(ds / "cams" / c / "camera.json") for c in cams}
    problem, _ = load_problem(ds, meta, init, est, list(conf["matchers"]))
    cp_file = tw / "control_points.csv"
    cp = io.read_control_points(cp_file) if cp_file.is_file() else None
    return problem, rm.options_from_conf(conf, setting, est), gt_eval.read_ground_truth(tw / "ground_truth"), cp


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--twin", default="rottpor")
    ap.add_argument("--variant", default="single-magsac-SO")
    ap.add_argument("--results", type=Path, default=REPO / "results")
    ap.add_argument("--twins-dir", type=Path, default=REPO / "results" / "twins")
    a = ap.parse_args()
    problem, opts, gt, cp = load_twin_variant(a.results, a.twins_dir, a.twin, a.variant)
    res = sfm.reconstruct(problem, opts)
    st = res.state

    def cam_of(c):
        f, cx, cy, k = st.intr[c]
        Iw = problem.cams[c].intrinsics
        return Camera(problem.names[c], Intrinsics(Iw.width, Iw.height, f, cx, cy, k), st.poses[c])

    est_c = [cam_of(0), cam_of(1)]
    gt_c = [gt["cameras"][problem.names[0]][0], gt["cameras"][problem.names[1]][0]]

    def samp(cc, ua, ub):
        return sampson_distance(fundamental_from_cameras(cc[0], cc[1]), cc[0].intrinsics.undistort_pixels(ua),
                                cc[1].intrinsics.undistort_pixels(ub))

    _, ua, ub = sfm.static_pair_correspondences(problem, 0, 1)
    p = cp.pivot_table(index="point_id", columns="camera", values=["x", "y"])
    ca = np.c_[p[("x", problem.names[0])], p[("y", problem.names[0])]]
    cb = np.c_[p[("x", problem.names[1])], p[("y", problem.names[1])]]
    g = gt_eval.gt_errors(problem, st, gt["cameras"])
    print(f"{a.twin} {a.variant}: rotation error {g['rotation_error_deg']:.2f} deg, translation direction "
          f"{g['translation_direction_error_deg']:.1f} deg, focal {g['focal_error_pct']:.1f} %")
    print(f"  {len(ua)} static matches: Sampson median {np.median(samp(est_c, ua, ub)):.3f} px under the reconstruction, "
          f"{np.median(samp(gt_c, ua, ub)):.3f} px under the true cameras ({np.mean(samp(gt_c, ua, ub) > 2):.1%} > 2 px)")
    print(f"  {len(ca)} control points: Sampson median {np.median(samp(est_c, ca, cb)):.1f} px under the reconstruction, "
          f"{np.median(samp(gt_c, ca, cb)):.3f} px under the true cameras")
    for name, m, c in ((problem.names[0], ua, ca), (problem.names[1], ub, cb)):
        print(f"  {name} image rows: matches {np.percentile(m[:, 1], [0, 50, 90, 100]).round().tolist()} (min, median, p90, "
              f"max); control points {np.percentile(c[:, 1], [0, 50, 100]).round().tolist()} (min, median, max)")
    print("  initial focals from the truth (principal point at the centre), times s:")
    for s in (1.0, 0.9, 0.8):
        init_c = []
        for c in problem.cams:
            Ig = gt["cameras"][c.name][0].intrinsics
            init_c.append(replace(c, intrinsics=Intrinsics(Ig.width, Ig.height, Ig.f * s, Ig.width / 2, Ig.height / 2, Ig.k)))
        p2 = replace(problem, cams=init_c)
        r2 = sfm.reconstruct(p2, opts)
        g2 = gt_eval.gt_errors(p2, r2.state, gt["cameras"])
        sig = r2.info.get("pose_sigmas") or {}
        s1 = sig.get(problem.names[1], {})
        print(f"    s {s:.1f}: rotation {g2['rotation_error_deg']:.2f} deg, translation direction "
              f"{g2['translation_direction_error_deg']:.1f} deg, focal {g2['focal_error_pct']:.1f} %, e_cp "
              f"{ev.e_cp(p2, r2.state, cp)['all']['mean']:.1f} px; 1-sigma translation direction "
              f"{s1.get('translation_direction_deg', float('nan')):.1f} deg, focal {100 * s1.get('focal_rel', float('nan')):.1f} %")


if __name__ == "__main__":
    main()
