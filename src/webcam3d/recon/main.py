"""Stage entry points: one variant `{init}-{estimator}-{setting}` of a dataset, and the
choice of the recommended variant.

Output of a variant directory (DESIGN.md contract): sparse/ (COLMAP text model),
cameras.parquet, trajectories.parquet, metrics.json. The stage uses no ground truth: the rule
adapter adds its errors to the metrics (webcam3d.evaluation.reconstruction.add_ground_truth)
before the directory is written.
"""

from __future__ import annotations

import logging
import shutil
import time
from dataclasses import fields
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from webcam3d import io
from webcam3d.recon.metrics import e_cp, e_static, e_traj, front_fraction, sanity, scene_baseline_ratio
from webcam3d.recon.options import SETTINGS, InitError, ReconOptions, Result
from webcam3d.recon.output import cameras_table, colmap_description, trajectories_table
from webcam3d.recon.problem import Problem
from webcam3d.recon.sfm import reconstruct
from webcam3d.schemas import CAMERAS, TRAJECTORIES

log = logging.getLogger(__name__)

INITS = ("single", "two")
ESTIMATORS = ("ransac", "magsac")


def parse_variant(variant: str) -> tuple[str, str, str]:
    """'two-magsac-SD_sc' -> ('two', 'magsac', 'SD_sc'), checked."""
    parts = variant.split("-", 2)
    if len(parts) != 3 or parts[0] not in INITS or parts[1] not in ESTIMATORS or parts[2] not in SETTINGS:
        raise ValueError(f"variant {variant!r} is not {{single|two}}-{{ransac|magsac}}-{{{'|'.join(SETTINGS)}}}")
    return parts[0], parts[1], parts[2]


def options_from_conf(conf: dict, setting: str, estimator: str) -> ReconOptions:
    """ReconOptions from the `reconstruction:` config section (unknown keys are ignored)."""
    names = {f.name for f in fields(ReconOptions)}
    kw = {k: v for k, v in (conf or {}).items() if k in names and k not in ("setting", "estimator")}
    return ReconOptions(setting=setting, estimator=estimator, **kw)


def run_variant(problem: Problem, opts: ReconOptions,
                control_points: pd.DataFrame | None = None) -> tuple[Result | None, dict]:
    """Reconstruct and assess without ground truth. Returns (result or None, metrics record
    with status); the result carries the control points triangulated for e_cp."""
    t0, c0 = time.perf_counter(), time.process_time()
    try:
        res = reconstruct(problem, opts)
    except InitError as exc:
        log.warning("reconstruction failed: %s", exc)
        return None, {"status": "failed", "reason": str(exc), "setting": opts.setting,
                      "seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0}
    except (cv2.error, np.linalg.LinAlgError, RuntimeError, IndexError) as exc:  # numerics (OpenCV, GTSAM): fail this variant only
        log.exception("reconstruction failed in the optimisation")
        return None, {"status": "failed", "reason": f"numerical failure: {type(exc).__name__}: {exc}"[:300],
                      "setting": opts.setting, "seconds": time.perf_counter() - t0,
                      "cpu_seconds": time.process_time() - c0}
    st = res.state
    metrics = {
        "status": "ok", "reason": "", "setting": opts.setting, "estimator": opts.estimator,
        "registered": res.info["registered"], "n_cameras": len(problem.cams),
        "e_cp": e_cp(problem, st, control_points, res.control_points) if control_points is not None else None,
        "e_traj": e_traj(problem, st) if len(problem.dynamic) else None,
        "e_static": e_static(problem, st) if len(problem.static) else None,
        "sync": {problem.names[c]: {"alpha": st.sync[c][0], "beta": st.sync[c][1]} for c in st.poses},
        "intrinsics": {problem.names[c]: list(st.intr[c]) for c in st.poses},
        "reconstruction": {k: v for k, v in res.info.items() if k != "ba"},
        "ba": res.info["ba"],
    }
    if opts.setting in ("SD_un", "SD_sc") and not len(problem.dynamic):
        # a static + dynamic setting that got no dynamic correspondences is SO under another
        # name, with a synchronisation nobody measured: say so instead of passing it as ok
        metrics["status"] = "unreliable"
        metrics["reason"] = "no associated trajectories (synchronisation failed or found no track pairs): static only"
    elif opts.setting in ("SD_un", "SD_sc") and not st.splines:
        # every associated object was dropped as inconsistent (or none could be triangulated)
        metrics["status"] = "unreliable"
        metrics["reason"] = (f"no trajectory left ({len(res.info.get('objects_dropped') or [])} associated objects "
                             "dropped as inconsistent): static only")
    if len(res.info["registered"]) < len(problem.cams):
        missing = sorted(set(problem.names) - set(res.info["registered"]))
        metrics["reason"] = f"cameras not registered: {missing}"
    front, ratio = front_fraction(problem, st), scene_baseline_ratio(st)
    metrics["sanity"] = {"front_fraction": front, "scene_baseline_ratio": ratio}
    broken = sanity(metrics, front, ratio, opts.sanity_max_e_cp_px, opts.sanity_max_e_traj_px,
                       opts.sanity_min_front, opts.sanity_max_scene_baseline)
    drift = focal_drift(problem, st, opts)
    metrics["sanity"]["focal_drift_sigmas"] = drift
    far = {n: z for n, z in drift.items() if z > opts.sanity_max_focal_sigmas}
    if broken:
        metrics["status"] = "failed"
        metrics["reason"] = "sanity check: " + "; ".join(broken)
    elif far:
        _mark_unreliable(metrics, "the focal moved " + ", ".join(f"{n} {z:.1f} sigma" for n, z in far.items())
                         + f" (> {opts.sanity_max_focal_sigmas:g}) from its calibration")
    elif res.info.get("ambiguous"):
        _mark_unreliable(metrics, "ambiguous: " + res.info["ambiguous"])
    why = plane_prior_verdict(res.info.get("plane_prior"), opts)
    if why and metrics["status"] != "failed":  # also beside another reason (an unresolved ambiguity): it says why
        _mark_unreliable(metrics, why)
    why = pose_sigma_verdict(res.info.get("pose_sigmas"), opts)
    if why and metrics["status"] == "ok":
        _mark_unreliable(metrics, why)
    metrics["seconds"] = time.perf_counter() - t0
    metrics["cpu_seconds"] = time.process_time() - c0  # this process's CPU time: wall time without contention
    return res, metrics


def _mark_unreliable(metrics: dict, why: str) -> None:
    """Status unreliable, `why` appended to the reason."""
    metrics["status"] = "unreliable"
    metrics["reason"] = "; ".join(r for r in (metrics["reason"], why) if r)


def plane_prior_verdict(rec: dict | None, opts: ReconOptions) -> str:
    """Why a variant is unreliable after the ground-plane prior (focal_search.plane_prior), or "": the
    relation is still violated, the prior did not pin the focal down, or (no relation) the
    BA cost is flat along the focal family so nothing determines the focal."""
    if not rec:
        return ""
    if rec.get("met") is False:
        return f"focal not determined: ground-plane prior not met ({rec['reason']})"
    if rec.get("applied"):
        if rec["sigma_rel"] > opts.plane_prior_max_sigma_rel:
            return (f"focal not determined: {rec['sigma_rel']:.1%} 1-sigma after the ground-plane prior "
                    f"(> {opts.plane_prior_max_sigma_rel:.0%})")
        return ""
    if rec.get("focal_observable") is False:
        return (f"focal not observable: the BA cost rises only {rec['cost_rise_rel']:.2%} over "
                f"+-{rec['probe_step_rel']:.0%} focal (a family of reconstructions fits equally) and no ground-plane "
                f"prior ({rec['reason']})")
    return ""


def pose_sigma_verdict(sigmas: dict | None, opts: ReconOptions) -> str:
    """Why a variant is unreliable from the marginal 1-sigmas of its final BA
    (marginals.relative_pose_sigmas, {camera: {translation_direction_deg, rotation_deg, focal_rel}}),
    or "": a translation direction or a focal that the data leave this uncertain is not a
    result, however small the reprojection errors (a far scene with a short baseline, or
    the focal family of a near-degenerate pair, fits a wide range of poses equally)."""
    if not sigmas:
        return ""
    if "indeterminant" in sigmas:
        return ""  # unknown (GTSAM marginals failed on a large problem): no verdict either way
    why = []
    tdir = {n: v["translation_direction_deg"] for n, v in sigmas.items() if "translation_direction_deg" in v}
    far = {n: z for n, z in tdir.items() if z > opts.sanity_max_tdir_sigma_deg}
    if far:
        why.append("translation direction " + ", ".join(f"{n} {z:.1f} deg" for n, z in far.items())
                   + f" 1-sigma (> {opts.sanity_max_tdir_sigma_deg:g})")
    foc = {n: v["focal_rel"] for n, v in sigmas.items() if "focal_rel" in v}
    far = {n: z for n, z in foc.items() if z > opts.sanity_max_focal_sigma_rel}
    if far:
        why.append("focal " + ", ".join(f"{n} {z:.1%}" for n, z in far.items())
                   + f" 1-sigma (> {opts.sanity_max_focal_sigma_rel:.1%})")
    return ("pose not determined by the data: " + "; ".join(why) + " from the BA marginals at sigma_px "
            f"{opts.sigma_px:g}") if why else ""


def focal_drift(problem: Problem, state, opts: ReconOptions) -> dict[str, float]:
    """Per registered camera whose calibration reported a focal sigma: how many prior sigmas
    (as the BA used them) the optimised focal lies from the calibrated one. A large drift means
    the reconstruction contradicts an independent calibration (in the focal/depth valley of
    near-degenerate pairs, trajectory errors can pull the focal far)."""
    out = {}
    for c in state.poses:
        cam = problem.cams[c]
        if cam.prior != "weak" or not cam.f_sigma_rel or not opts.f_prior_from_calibration:
            continue
        f0 = cam.intrinsics.f
        sig = float(np.clip(opts.f_prior_inflation * cam.f_sigma_rel, 0.01, opts.f_prior_rel)) * f0
        out[cam.name] = float(abs(state.intr[c][0] - f0) / sig)
    return out


def write_variant(out_dir: str | Path, problem: Problem, res: Result | None, metrics: dict) -> Path:
    """Write the reconstruction directory; a failed variant still gets every file (empty tables,
    an empty COLMAP model) so downstream summaries build."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if res is None:
        io.write_colmap_text(out_dir / "sparse", [])
        empty = pd.DataFrame({c: pd.Series(dtype={"i": "int64", "f": float, "U": object}[k]) for c, k in CAMERAS.columns.items()})
        io.write_table(empty, out_dir / "cameras.parquet", CAMERAS)
        io.write_table(trajectories_table(problem, _EmptyState()), out_dir / "trajectories.parquet", TRAJECTORIES)
    else:
        cams, pts, obs = colmap_description(problem, res.state)
        io.write_colmap_text(out_dir / "sparse", cams, pts, obs)
        io.write_table(cameras_table(problem, res.state), out_dir / "cameras.parquet", CAMERAS)
        io.write_table(trajectories_table(problem, res.state), out_dir / "trajectories.parquet", TRAJECTORIES)
    io.write_json(metrics, out_dir / "metrics.json")
    return out_dir


class _EmptyState:
    splines: dict = {}
    spline_object: dict = {}
    poses: dict = {}
    sync: dict = {}

    def times(self, dyn):
        return np.full(len(dyn), np.nan)


def variant_score(metrics: dict) -> tuple:
    """Ranking key of a variant without ground truth (smaller is better): first the number of
    unregistered cameras, then e_cp mean (px, if control points exist) plus median e_traj (px,
    if trajectories exist), then the median static reprojection error."""
    if metrics.get("status") != "ok":
        return (np.inf,)
    missing = metrics.get("n_cameras", 0) - len(metrics.get("registered", []))

    def get(rec, key):
        v = (rec or {}).get("all", {}).get(key)
        return v if v is not None else np.nan

    parts = [get(metrics.get("e_cp"), "mean"), get(metrics.get("e_traj"), "median")]
    parts = [p for p in parts if np.isfinite(p)]
    score = sum(parts) if parts else get(metrics.get("e_static"), "median")
    return (missing, score if np.isfinite(score) else np.inf)


def choose_recommended(variant_dirs: list[str | Path], out_dir: str | Path) -> Path:
    """Copy the best variant (variant_score) to out_dir, adding `recommended` and the ranking
    to its metrics.json. If none is ok, out_dir gets the first unreliable variant (a
    reconstruction with the reason it is not trusted), else the first variant's failed record."""
    recs = [(Path(d), io.read_json(Path(d) / "metrics.json")) for d in variant_dirs]
    ranked = sorted(recs, key=lambda r: (variant_score(r[1]), r[1].get("status") != "unreliable"))
    best_dir, best = ranked[0]
    out_dir = Path(out_dir)
    if out_dir.exists():
        shutil.rmtree(out_dir)
    shutil.copytree(best_dir, out_dir)
    best = dict(best)
    best["recommended"] = best_dir.name
    best["ranking"] = [{"variant": d.name, "status": m.get("status"), "score": list(variant_score(m))} for d, m in ranked]
    best["rule"] = ("only ok variants (not failed, not unreliable: sanity checks on e_cp, e_traj, cheirality and scale, "
                    "and no unresolved two-view ambiguity); fewest unregistered cameras, then smallest mean e_cp + "
                    "median e_traj (px); without an ok one the first unreliable one; no ground truth used")
    io.write_json(best, out_dir / "metrics.json")
    return out_dir


def camera_meta(ds_conf: dict) -> dict[str, dict]:
    """width, height, fps per camera from the dataset config (video container or given keys)."""
    meta = {}
    for name, c in ds_conf["cameras"].items():
        rec = {k: c[k] for k in ("width", "height", "fps") if k in c}
        if c.get("video") and not {"width", "height", "fps"} <= set(rec):
            info = io.video_info(c["video"])
            rec = {"width": info["width"], "height": info["height"], "fps": info["fps"]} | rec
        if not {"width", "height", "fps"} <= set(rec):
            raise io.InputError(f"camera {name}: needs a video or width, height and fps in the dataset config")
        meta[name] = rec
    return meta


def reconstruct_variant(conf: dict, ds_conf: dict, ds_dir: str | Path,
                        variant: str) -> tuple[Problem, Result | None, dict]:
    """Reconstruct variant `variant` of the dataset whose stage outputs are in ds_dir
    (results/{ds}): (problem, result or None, metrics record).

    ds_conf: the resolved dataset entry (cameras, control_points, reference). Camera facts
    come from ds_dir/cams/{cam}/camera.json (frames stage) or the entry; known intrinsics given
    in the entry (`intrinsics: {f, cx, cy, k}`) replace the calibration as the initial value and
    prior centre."""
    from dataclasses import replace as dc_replace

    from webcam3d.camera import Intrinsics
    from webcam3d.recon.inputs import load_problem
    from webcam3d.sources import tracks_only

    ds_dir = Path(ds_dir)
    init, estimator, setting = parse_variant(variant)
    meta = {}
    for name, c in ds_conf["cameras"].items():
        rec = ds_dir / "cams" / name / "camera.json"
        meta[name] = io.read_json(rec) if rec.is_file() else camera_meta({"cameras": {name: c}})[name]
    problem, notes = load_problem(ds_dir, meta, init, estimator, list(conf.get("matchers", ["sift", "learned"])),
                                  tracks_only=tuple(tracks_only(ds_conf["cameras"])))
    for i, cam in enumerate(problem.cams):
        given = ds_conf["cameras"][cam.name].get("intrinsics")
        if given:
            I = cam.intrinsics
            problem.cams[i] = dc_replace(cam, intrinsics=Intrinsics(I.width, I.height, float(given["f"]),
                                                                    float(given.get("cx", I.width / 2)),
                                                                    float(given.get("cy", I.height / 2)),
                                                                    float(given.get("k", 0.0))))
            notes.append(f"{cam.name}: intrinsics given in the config used as the prior")
    ref = ds_conf.get("reference")
    if ref in problem.names and problem.names.index(ref) != problem.ref:
        notes.append(f"sync reference is {problem.names[problem.ref]}, config reference {ref}")
    log.info("%s: %d static observations, %d dynamic observations; %s", variant, len(problem.static),
             len(problem.dynamic), "; ".join(notes) or "all inputs present")
    cp = io.read_control_points(ds_conf["control_points"]) if ds_conf.get("control_points") else None
    res, metrics = run_variant(problem, options_from_conf(conf, setting, estimator), cp)
    metrics["variant"] = variant
    metrics["input_notes"] = notes
    log.info("%s: %s %s in %.1f s (%.1f s CPU)", variant, metrics["status"], metrics.get("reason", ""), metrics["seconds"],
             metrics["cpu_seconds"])
    return problem, res, metrics


def main(conf: dict, ds_conf: dict, ds_dir: str | Path, variant: str, output: str | Path) -> Path:
    """Rule entry without ground truth: reconstruct_variant, then write the reconstruction
    directory `output` (write_variant)."""
    problem, res, metrics = reconstruct_variant(conf, ds_conf, ds_dir, variant)
    return write_variant(output, problem, res, metrics)
