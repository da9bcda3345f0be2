"""Benchmark of webcam3d.sync: twins (ground truth) and the real drone datasets.

    PYTHONPATH=src nice -n 10 python benchmarks/sync.py [--twins] [--drone 1 2 3] [--pairs all|ref]

Drone: tracks are the hand labels (webcam3d.io.read_supplied_tracks, frames as in the files),
undistorted with the OpenCV calibration of each camera; fps from the calibration files; no
offsets are given (search range from the config default). Errors in frames of each camera
against the dataset3 README tables (reference cam0), mean and max over that camera's
detections. Twins: see --help.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
import time
from dataclasses import asdict
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from webcam3d.io import read_supplied_tracks
from webcam3d.sync import SyncConf, solve_cameras, sync_pair

REPO = Path(__file__).resolve().parents[1]
SHARED = next((p / "shared" for p in REPO.parents if (p / "shared" / "data" / "real").is_dir()), REPO.parent / "shared")
DRONE = SHARED / "data" / "real" / "drone"
CALIB_FILE = {"mate10": "mate10_1", "sonyG": "sonyG_1"}  # dataset3 fps agree with the tables for these

# dataset3 README tables, reference row cam0: frame_k = alpha * frame_0 + beta
D3_ALPHA = [1.0000, 0.5005, 0.4960, 0.4171, 0.5000, 0.8341]
D3_BETA = [0.00, 1013.95, 546.98, 251.16, 961.02, 137.51]


def drone_camera(ds: Path, k: int, model: str):
    js = json.loads((DRONE / "calibration" / model / f"{CALIB_FILE.get(model, model)}.json").read_text())
    K = np.array(js["K-matrix"], float)
    dist = np.array(js["distCoeff"], float)

    def undistort(uv, K=K, dist=dist):
        return cv2.undistortPoints(uv.reshape(-1, 1, 2).astype(np.float64), K, dist, P=K).reshape(-1, 2)

    tracks = read_supplied_tracks(ds / "detections" / f"cam{k}.txt")
    return tracks, float(js["fps"]), undistort


def run_drone(n: int, conf: SyncConf, pair_mode: str, cycle_tol: float = 2.0) -> None:
    ds = DRONE / f"dataset{n}"
    models = [ln.split("-")[1].strip() for ln in (ds / "cameras.txt").read_text().splitlines() if ln.strip()]
    cams = [f"cam{k}" for k in range(len(models))]
    data = {c: drone_camera(ds, k, m) for k, (c, m) in enumerate(zip(cams, models))}
    pairs = [(a, b) for i, a in enumerate(cams) for b in cams[i + 1:]]
    if pair_mode == "ref":
        pairs = [p for p in pairs if p[0] == cams[0]]
    results = {}
    print(f"\n## drone dataset{n}: {len(cams)} cameras ({', '.join(models)}), {len(pairs)} pairs, no offsets given")
    print("| pair | status | a | b (frames) | sigma b | model | peak ratio | inliers | wall s | cpu s | reason |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for a, b in pairs:
        ta, fa, ua = data[a]
        tb, fb, ub = data[b]
        t, c = time.perf_counter(), time.process_time()
        r = sync_pair(ta, tb, fa, fb, conf, None, ua, ub, names=(a, b))
        dt, dc = time.perf_counter() - t, time.process_time() - c
        results[(a, b)] = r
        q = r if r["status"] == "ok" else (r.get("candidate") or r)  # an ambiguous pair: its candidate
        st = r["status"] + (f" (candidate {q['status']})" if q is not r else "")
        print(f"| {a}__{b} | {st} | {q.get('a', float('nan')):.6f} | {q.get('b', float('nan')):.2f} | "
              f"{q.get('sigma_b', float('nan')):.3f} | {r.get('model', '')} | {r.get('peak_ratio', float('nan')):.2f} | "
              f"{q.get('n_inliers', 0)} | {dt:.1f} | {dc:.1f} | {r.get('reason', '')[:150]} |")
    fps = {c: data[c][1] for c in cams}
    glob = solve_cameras(cams, fps, results, cycle_tol_frames=cycle_tol)
    print(f"\njoint solve: status {glob['status']}, pairs used {len(glob['pairs_used'])}, rejected {glob['pairs_rejected']}")
    print(f"candidate edges accepted by cycle consistency (tolerance {cycle_tol} frames): "
          f"{glob['pairs_accepted_by_cycles'] or 'none'}")
    for k, v in glob["candidates"].items():
        print(f"- candidate {k} (peak ratio {v['peak_ratio']:.2f}): {'accepted' if v['accepted'] else 'rejected'}, {v['reason']}")
    if glob["cycle_residuals"]:
        cr = np.array([abs(c["offset_residual_frames"]) for c in glob["cycle_residuals"]])
        print(f"cycle residuals (|offset|, frames of the third camera): median {np.median(cr):.2f}, max {cr.max():.2f}"
              f" over {len(cr)} triangles")
    if n != 3:
        print("(no ground-truth synchronisation for this dataset: pairwise and cycle consistency only)")
        return
    print("\n| camera | fps | est a | est b | gt a | gt b | mean err (frames) | max err (frames) | note |")
    print("|---|---|---|---|---|---|---|---|---|")
    g0 = glob["cameras"][cams[0]]
    for k, c in enumerate(cams[1:], start=1):
        g = glob["cameras"][c]
        if g["status"] != "ok":
            print(f"| {c} | {fps[c]:.3f} | - | - | {D3_ALPHA[k]} | {D3_BETA[k]} | - | - | {g['reason']} |")
            continue
        a_est = g0["alpha"] / g["alpha"]
        b_est = (g0["beta"] - g["beta"]) / g["alpha"]
        j = data[c][0].frame.to_numpy(float)
        f0 = (j - D3_BETA[k]) / D3_ALPHA[k]
        f0_range = data[cams[0]][0].frame
        m = (f0 >= 1) & (f0 <= f0_range.max())
        err = np.abs(a_est * f0[m] + b_est - j[m])
        note = "Mate7: labels drift against the 30 fps timebase (data README)" if models[k] == "mate7" else ""
        print(f"| {c} | {fps[c]:.3f} | {a_est:.5f} | {b_est:.2f} | {D3_ALPHA[k]} | {D3_BETA[k]} | {err.mean():.2f} | "
              f"{err.max():.2f} | {note} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--drone", type=int, nargs="*", default=[])
    ap.add_argument("--twins", nargs="*", default=None)
    ap.add_argument("--pairs", default="all", choices=["all", "ref"])
    ap.add_argument("--sync-conf", default="{}", help="JSON overrides of SyncConf (drone and twins)")
    ap.add_argument("--cycle-tol", type=float, default=2.0, help="drone: solve_cameras cycle_tol_frames")
    ap.add_argument("--proxies", action="store_true", help="synthetic stand-ins at the twins' fps pairs")
    ap.add_argument("--modes", nargs="*", default=None, help="twin modes to run (traj-raw traj-calib oracle-F static)")
    ap.add_argument("--workflow", nargs="*", default=None, help="twins whose workflow sync.json to score (end to end)")
    ap.add_argument("--twins-dir", type=Path, default=REPO / "results" / "twins", help="ground truth of the twins")
    ap.add_argument("--stage", nargs="*", default=None,
                    help="twins on which to re-run the sync stage from --results' upstream outputs (end to end)")
    ap.add_argument("--results", type=Path, default=REPO / "results", help="results directory read by --stage")
    ap.add_argument("--out", type=Path, default=REPO / "results" / "sync_benchmark", help="where --stage writes")
    ap.add_argument("--truth", nargs="*", default=None,
                    help="twins: is the offset determinable from --results' tracks? score curve with the TRUE F")
    ap.add_argument("--truth-gt-tracks", action="store_true",
                    help="--truth on ground-truth object centres + 0.5 px noise instead of our tracks")
    ap.add_argument("--truth-no-sync", action="store_true", help="--truth: score curve only (no sync_pair with the true F)")
    ap.add_argument("-v", action="store_true")
    args = ap.parse_args()
    logging.basicConfig(level=logging.INFO if args.v else logging.WARNING, stream=sys.stderr)
    conf = SyncConf.from_dict(json.loads(args.sync_conf))
    print(f"sync benchmark; conf overrides {args.sync_conf}; search ±{conf.search_range_s} s, coarse {conf.coarse_step_s} s, fine {conf.fine_step_s} s")
    for n in args.drone:
        run_drone(n, conf, args.pairs, args.cycle_tol)
    if args.twins is not None:
        run_twins(args.twins, conf, modes_wanted=args.modes)
    if args.proxies:
        run_proxies(conf)
    if args.workflow is not None:
        run_workflow(args.workflow or TWIN_NAMES, args.twins_dir)
    if args.truth is not None:
        run_truth(args.truth or TWIN_NAMES, args.results, args.twins_dir, conf, args.truth_gt_tracks,
                  not args.truth_no_sync)
    if args.stage is not None:
        run_stage(args.stage or TWIN_NAMES, args.results, args.twins_dir, args.out, asdict(conf))


TWIN_NAMES = ["croatia", "newyork", "timesq", "aalshav", "branhot", "branpor", "rottpor", "texair", "lauwhav"]


def _twin_tracks(name: str, cam: str, vis: pd.DataFrame, rng: np.random.Generator, noise_px: float):
    """The tracking stage's tracks when they exist, else ground-truth projections + noise."""
    path = REPO / "results" / name / "cams" / cam / "tracks.parquet"
    if path.is_file():
        from webcam3d import io, schemas

        return io.read_table(path, schemas.TRACKS), "tracking"
    v = vis[vis.camera == cam]
    for col in ("visible", "in_image"):
        if col in v:
            v = v[v[col].astype(bool)]
    if "occluded" in v:
        v = v[~v.occluded.astype(bool)]
    xy = v[["x", "y"]].to_numpy(float) + rng.normal(0, noise_px, (len(v), 2))
    t = pd.DataFrame({"track_id": v.object_id.astype(np.int64).to_numpy(), "frame": v.frame.astype(np.int64).to_numpy(),
                      "x": xy[:, 0], "y": xy[:, 1], "w": 0.0, "h": 0.0, "score": 1.0})
    return t, f"ground-truth projections + {noise_px} px noise"


def _track_objects(tracks: pd.DataFrame, vis: pd.DataFrame, cam: str) -> dict[int, int]:
    """track_id -> object_id by majority of the nearest visible object (within 15 px) per frame."""
    v = vis[vis.camera == cam]
    m = tracks.merge(v[["frame", "object_id", "x", "y"]], on="frame", suffixes=("", "_gt"))
    m["d"] = np.hypot(m.x - m.x_gt, m.y - m.y_gt)
    m = m.sort_values("d").drop_duplicates(["track_id", "frame"])
    m = m[m.d < 15]
    if m.empty:
        return {}
    return m.groupby("track_id").object_id.agg(lambda s: int(s.mode().iloc[0])).to_dict()


def _frame_objects(tracks: pd.DataFrame, vis: pd.DataFrame, cam: str) -> pd.DataFrame:
    """Per track row: the nearest visible object within 15 px in that frame (track_id, frame, object_id)."""
    v = vis[vis.camera == cam]
    m = tracks[["track_id", "frame", "x", "y"]].merge(v[["frame", "object_id", "x", "y"]], on="frame", suffixes=("", "_gt"))
    m["d"] = np.hypot(m.x - m.x_gt, m.y - m.y_gt)
    m = m.sort_values("d").drop_duplicates(["track_id", "frame"])
    return m[m.d < 15][["track_id", "frame", "object_id"]]


def _pair_true_in_interval(q: dict, fo_a: pd.DataFrame, fo_b: pd.DataFrame, fps_a: float, a_true: float,
                           b_true: float) -> bool:
    """Whether the two tracks of an associated pair follow the same object over the pair's own interval
    (t_a on a's clock; b's frames through the true mapping): a tracker's identity switch elsewhere
    in a track does not make the association false."""
    f0, f1 = q["t_a"][0] * fps_a, q["t_a"][1] * fps_a
    ga = fo_a[(fo_a.track_id == q["track_a"]) & fo_a.frame.between(f0, f1)]
    gb = fo_b[(fo_b.track_id == q["track_b"]) & fo_b.frame.between(a_true * f0 + b_true, a_true * f1 + b_true)]
    if ga.empty or gb.empty:
        return False
    return int(ga.object_id.mode().iloc[0]) == int(gb.object_id.mode().iloc[0])


def _analytic_twin(name: str, seed: int, noise_px: float, rng: np.random.Generator):
    """Ground truth of a twin without rendering: webcam3d.synth's world (same seed as the
    workflow), analytic visibility (in image, big enough, not hidden by the static scene) and
    projected object centres + noise, per camera: {cam: (Camera, fps, t0, tracks)}."""
    from webcam3d.synth.generate import build_world, n_frames, resolve_spec, visible_samples

    spec = resolve_spec(name)
    world = build_world(spec, seed)
    out = {}
    for c, (cam, fps, t0) in enumerate(world.cams):
        j = np.arange(n_frames(spec, fps))
        vis = visible_samples(world, t0 + j / fps)[c]  # [objects x frames]
        oi, fi = np.nonzero(vis)
        P = world.objects.position(t0 + j[fi] / fps, oi)
        uv, _ = cam.project(P)
        uv = uv + rng.normal(0, noise_px, uv.shape)
        t = pd.DataFrame({"track_id": oi.astype(np.int64), "frame": j[fi].astype(np.int64), "x": uv[:, 0], "y": uv[:, 1],
                          "w": 0.0, "h": 0.0, "score": 1.0}).sort_values(["track_id", "frame"])
        out[cam.name] = (cam, fps, t0, t.reset_index(drop=True))
    return out


def run_twins(names, conf: SyncConf, noise_px: float = 0.5, seed: int = 0, modes_wanted=None) -> None:
    from webcam3d.camera import fundamental_from_cameras

    names = names or TWIN_NAMES
    print("\n## twins: beta error = max over the overlap of the mapping error, frames of the faster camera; alpha error")
    print(f"tracks: the tracking stage's results/<twin>/cams/<cam>/tracks.parquet when present, else ground-truth "
          f"object centres (webcam3d.synth world, seed {seed}, analytic visibility) + {noise_px} px noise. Modes: "
          "`traj-raw` trajectory-only on distorted pixels (no calibration, no static F); `traj-calib` trajectory-only "
          "on tracks undistorted with the true intrinsics (stand-in for calib_single); `oracle-F` undistorted + the "
          "true F (upper bound); `static <file>` the matching stage's verified F when it exists")
    print("| twin | fps a/b | offset s | tracks | mode | status | model | beta err (frames fast) | alpha err % | "
          "pairs true/assoc | peak ratio | wall / cpu s | reason |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        rng = np.random.default_rng(seed)
        tw = _analytic_twin(name, seed, noise_px, rng)
        cams = sorted(tw)
        for i, ca in enumerate(cams):
            for cb in cams[i + 1:]:
                cam_a, fps_a, t0_a, ta = tw[ca]
                cam_b, fps_b, t0_b, tb = tw[cb]
                src = f"GT centres + {noise_px} px"
                obj_a = {t: t for t in ta.track_id.unique()}
                obj_b = {t: t for t in tb.track_id.unique()}
                trk_a = REPO / "results" / name / "cams" / ca / "tracks.parquet"
                trk_b = REPO / "results" / name / "cams" / cb / "tracks.parquet"
                if trk_a.is_file() and trk_b.is_file():
                    from webcam3d import io, schemas

                    vis = pd.concat([tw[c][3].assign(camera=c, object_id=tw[c][3].track_id) for c in (ca, cb)])
                    ta, tb = io.read_table(trk_a, schemas.TRACKS), io.read_table(trk_b, schemas.TRACKS)
                    obj_a, obj_b = _track_objects(ta, vis, ca), _track_objects(tb, vis, cb)
                    src = "tracking"
                a_true, b_true = fps_b / fps_a, fps_b * (t0_a - t0_b)
                ua, ub = cam_a.intrinsics.undistort_pixels, cam_b.intrinsics.undistort_pixels
                modes = [("traj-raw", None, None, None), ("traj-calib", None, ua, ub),
                         ("oracle-F", fundamental_from_cameras(cam_a, cam_b), ua, ub)]
                for vf in sorted((REPO / "results" / name / "pairs" / f"{ca}__{cb}").glob("verified_*.json")):
                    from webcam3d.io import read_json

                    v = read_json(vf)
                    if v.get("status") == "ok" and v.get("F") is not None:
                        und = v.get("frame") == "undistorted"
                        modes.append((f"static {vf.stem}" + (" (GT undist.)" if und else ""), np.asarray(v["F"], float),
                                      ua if und else None, ub if und else None))
                for mode, F, u_a, u_b in modes:
                    if modes_wanted and mode.split()[0] not in modes_wanted:
                        continue
                    t, c = time.perf_counter(), time.process_time()
                    r = sync_pair(ta, tb, fps_a, fps_b, conf, F, u_a, u_b, names=(ca, cb))
                    dt = f"{time.perf_counter() - t:.0f} / {time.process_time() - c:.0f}"
                    fast = max(fps_a, fps_b)
                    head = f"| {name} | {fps_a:g}/{fps_b:g} | {t0_b - t0_a:+.2f} | {src} | {mode} |"
                    if r["status"] == "ok":
                        fa = ta.frame.to_numpy(float)
                        fb_true = a_true * fa + b_true
                        fa = fa[(fb_true >= tb.frame.min()) & (fb_true <= tb.frame.max())]
                        fa = fa if len(fa) else ta.frame.to_numpy(float)
                        err = np.abs((r["a"] - a_true) * fa + r["b"] - b_true).max() * fast / fps_b
                        aerr = abs(r["a"] / a_true - 1) * 100
                        pairs = r["track_pairs"]
                        true = sum(1 for p in pairs if obj_a.get(p["track_a"], -1) == obj_b.get(p["track_b"], -2))
                        ok = err <= 0.25 and aerr <= 0.1 and (not pairs or true / len(pairs) >= 0.9)
                        print(f"{head} ok {'✓' if ok else '✗'} | {r['model']}{' static' if r['F_source'] == 'static' else ''} | "
                              f"{err:.3f} | {aerr:.4f} | {true}/{len(pairs)} | {r['peak_ratio']:.2f} | {dt} | |")
                    else:
                        print(f"{head} failed | {r.get('model', '')} | - | - | - | {r.get('peak_ratio', float('nan')):.2f} | "
                              f"{dt} | {r['reason']} |")
                    sys.stdout.flush()


def _score_twin_record(r: dict, name: str, twins_dir: Path, results: Path, cpu: float) -> str:
    """One table row: a pair's sync record against the twin's ground truth (fps, t0; visibility
    for the track -> object assignment of the associated track pairs)."""
    from webcam3d import io, schemas

    gt = json.loads((twins_dir / name / "ground_truth" / "cameras.json").read_text())
    ca, cb = r["camera_a"], r["camera_b"]
    fa, fb = gt[ca]["fps"], gt[cb]["fps"]
    a_true, b_true = fb / fa, fb * (gt[ca]["t0"] - gt[cb]["t0"])
    head = (f"| {name} | {ca}__{cb} | {r['status']} | {r.get('pixels', '')} ({r.get('undistortion_source', '')}) | "
            f"{r.get('F_source', '')} | {r.get('model', '')} | ")
    if r["status"] != "ok":
        return f"{head}- | - | - | - | {r.get('peak_ratio', float('nan')):.2f} | {cpu:.0f} | {r.get('reason', '')[:160]} |"
    # results/all_datasets/sync.md's metric: |beta_b - beta_b true| (s, reference a) x the faster fps
    e0 = abs(r["beta_b"] - (gt[cb]["t0"] - gt[ca]["t0"])) * max(fa, fb)
    vis = pd.read_parquet(twins_dir / name / "ground_truth" / "visibility.parquet")
    ta = io.read_table(results / name / "cams" / ca / "tracks.parquet", schemas.TRACKS)
    tb = io.read_table(results / name / "cams" / cb / "tracks.parquet", schemas.TRACKS)
    f = ta.frame.to_numpy(float)
    fbt = a_true * f + b_true
    f = f[(fbt >= tb.frame.min()) & (fbt <= tb.frame.max())]
    err = np.abs((r["a"] - a_true) * f + r["b"] - b_true).max() * max(fa, fb) / fb
    oa, ob = _track_objects(ta, vis, ca), _track_objects(tb, vis, cb)
    pairs = r["track_pairs"]
    true = sum(1 for q in pairs if oa.get(q["track_a"], -1) == ob.get(q["track_b"], -2))
    fo_a, fo_b = _frame_objects(ta, vis, ca), _frame_objects(tb, vis, cb)
    true_iv = sum(_pair_true_in_interval(q, fo_a, fo_b, fa, a_true, b_true) for q in pairs)
    aerr = abs(r["a"] / a_true - 1) * 100
    ok = err <= 0.25 and aerr <= 0.1 and (not pairs or true_iv / len(pairs) >= 0.9)
    return (f"{head}{err:.3f} {'✓' if ok else '✗'} | {e0:.3f} | {aerr:.4f} | {true}/{len(pairs)} ; {true_iv}/{len(pairs)} | "
            f"{r['peak_ratio']:.2f} | {cpu:.0f} | |")


TWIN_HEAD = ("| twin | pair | status | pixels | F source | model | beta err, max over overlap (frames fast) | "
             "beta err at frame 0 (sync.md metric) | alpha err % | "
             "pairs true/assoc (track majority ; over the pair's interval) | peak ratio | cpu s | reason |\n"
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|")


def run_workflow(names, twins_dir: Path) -> None:
    """The workflow's results/<twin>/pairs/<pair>/sync.json (our own tracks, end to end) against the
    twin's ground truth (<twins_dir>/<twin>/ground_truth: cameras.json fps and t0, visibility.parquet
    for the track -> object assignment). CPU s from logs/benchmark/<twin>/sync/<pair>.tsv."""
    print("\n## twins end to end (workflow sync.json on our own tracks): beta error = max over the overlap, "
          "frames of the faster camera")
    print(TWIN_HEAD)
    for name in names:
        for sj in sorted((REPO / "results" / name / "pairs").glob("*/sync.json")):
            r = json.loads(sj.read_text())
            bench = REPO / "logs" / "benchmark" / name / "sync" / f"{r['camera_a']}__{r['camera_b']}.tsv"
            cpu = pd.read_csv(bench, sep="\t").cpu_time.iloc[-1] if bench.is_file() else float("nan")
            print(_score_twin_record(r, name, twins_dir, REPO / "results", cpu))
            sys.stdout.flush()


def run_stage(names, results: Path, twins_dir: Path, out: Path, conf: dict) -> None:
    """Run the sync stage (webcam3d.sync.main_pair, default config) on the upstream outputs of
    another results directory (tracks, camera.json, verified matches, calib_single, calib_two_view;
    read only) and score each pair against the twin's ground truth. CPU s = process time of the
    pair (one process, single-threaded numpy advised: OMP_NUM_THREADS=1)."""
    import os

    from webcam3d.sync import PairInputs, main_pair

    print(f"\n## twins, sync stage re-run on {results} (our own tracks and calibration), load {os.getloadavg()}")
    print(TWIN_HEAD)
    for name in names:
        for pd_ in sorted((results / name / "pairs").glob("*__*")):
            ca, cb = pd_.name.split("__")
            cam = results / name / "cams"
            o = out / name / pd_.name
            o.mkdir(parents=True, exist_ok=True)
            opt = lambda p: p if p.is_file() else None  # noqa: E731
            c0 = time.process_time()
            inputs = PairInputs(cam / ca / "tracks.parquet", cam / cb / "tracks.parquet", cam / ca / "camera.json",
                                cam / cb / "camera.json", verified=opt(pd_ / "verified_learned_magsac.json"),
                                calib_a=opt(cam / ca / "calib_single.json"), calib_b=opt(cam / cb / "calib_single.json"),
                                calib_two_view=opt(pd_ / "calib_two_view.json"))
            r = main_pair(conf, inputs, o / "sync.json", (ca, cb)).record
            print(_score_twin_record(r, name, twins_dir, results, time.process_time() - c0))
            sys.stdout.flush()


def _covisible_s(vis: pd.DataFrame, gt: dict, ca: str, cb: str, dt: float = 0.1) -> float:
    """Object-seconds during which an object is visible in both cameras at the same world time."""
    keys = []
    for c in (ca, cb):
        v = vis[vis.camera == c]
        t = gt[c]["t0"] + v.frame.to_numpy(float) / gt[c]["fps"]
        keys.append(set(zip(v.object_id.to_numpy(), np.round(t / dt).astype(np.int64))))
    return len(keys[0] & keys[1]) * dt


def _visibility_tracks(vis: pd.DataFrame, cam: str, rng: np.random.Generator, noise_px: float = 0.5) -> pd.DataFrame:
    """Ground-truth tracks of one camera: visible object centres (visibility.parquet, distorted px)
    + noise, one track per object (perfect detection and identity)."""
    v = vis[vis.camera == cam]
    xy = v[["x", "y"]].to_numpy(float) + rng.normal(0, noise_px, (len(v), 2))
    return pd.DataFrame({"track_id": v.object_id.to_numpy(np.int64), "frame": v.frame.to_numpy(np.int64),
                         "x": xy[:, 0], "y": xy[:, 1], "w": 0.0, "h": 0.0, "score": 1.0})


def run_truth(names, results: Path, twins_dir: Path, conf: SyncConf, gt_tracks: bool = False,
              with_sync: bool = True) -> None:
    """Is the offset determinable at all from the tracks we have? Per twin pair: the tracking
    stage's tracks (results/<twin>/cams), undistorted with the TRUE intrinsics, scored with the
    TRUE F (webcam3d.camera.fundamental_from_cameras) over the whole search range exactly as
    sync_pair scores a static F (coarse curve, fine search around the peaks, peak ratio), then
    sync_pair itself with that F. Also: object speed (median |d xy / dt| of a's tracks, px/s),
    co-visible object-seconds (ground truth) and the share of a's track samples that have a
    track of b at the true mapped time."""
    from webcam3d import io, schemas
    from webcam3d.camera import fundamental_from_cameras
    from webcam3d.sync import epipolar_motion, fit_segments, sample_segments, subsample
    from webcam3d.sync.search import _search

    src = "ground-truth object centres + 0.5 px noise (visibility.parquet)" if gt_tracks else f"our own tracks ({results})"
    print(f"\n## twins: sync determinability with the TRUE F on {src}; offsets on the camera clocks tau_b = tau_a + offset")
    print("| twin | pair | true offset s | speed a px/s (median) | co-visible obj-s | a samples with b at truth | "
          "speed along / across epipolar lines px/s (median, true F, true offset) | across share | "
          "true-F peak s | peak err s | peak ratio | 2nd peak s | hill 80% s | sync_pair(true F) | beta err frames | "
          "alpha err % | cpu s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name in names:
        gtd = twins_dir / name / "ground_truth"
        gt = json.loads((gtd / "cameras.json").read_text())
        cams = io.read_gt_cameras(gtd)
        vis = pd.read_parquet(gtd / "visibility.parquet")
        names_c = sorted(gt)
        for i, ca in enumerate(names_c):
            for cb in names_c[i + 1:]:
                c0 = time.process_time()
                (cam_a, fa, t0a), (cam_b, fb, t0b) = cams[ca], cams[cb]
                if gt_tracks:
                    rng = np.random.default_rng(0)
                    ta, tb = _visibility_tracks(vis, ca, rng), _visibility_tracks(vis, cb, rng)
                else:
                    ta = io.read_table(results / name / "cams" / ca / "tracks.parquet", schemas.TRACKS)
                    tb = io.read_table(results / name / "cams" / cb / "tracks.parquet", schemas.TRACKS)
                F = fundamental_from_cameras(cam_a, cam_b)
                ua, ub = cam_a.intrinsics.undistort_pixels, cam_b.intrinsics.undistort_pixels
                segs_a, segs_b = fit_segments(ta, fa, conf, ua), fit_segments(tb, fb, conf, ub)
                off_true = t0a - t0b
                sa = sample_segments(segs_a, conf.sample_hz)
                sp = []
                for s in segs_a:
                    t = np.arange(s.t0 + 0.05, s.t1 - 0.05, 1.0 / conf.sample_hz)
                    if len(t):
                        sp.append(np.linalg.norm(s.spline(t + 0.05) - s.spline(t - 0.05), axis=1) / 0.1)
                speed = float(np.median(np.concatenate(sp))) if sp else float("nan")
                tbm = sa.t + off_true
                have = np.zeros(len(sa.t), bool)
                for s in segs_b:
                    have |= (tbm >= s.t0) & (tbm <= s.t1)
                lo = max(-conf.search_range_s, min(s.t0 for s in segs_b) - max(s.t1 for s in segs_a))
                hi = min(conf.search_range_s, max(s.t1 for s in segs_b) - min(s.t0 for s in segs_a))
                offs = np.arange(np.floor(lo / conf.coarse_step_s), np.ceil(hi / conf.coarse_step_s) + 1) * conf.coarse_step_s
                sv = _search(subsample(sa, conf.coarse_max_samples), subsample(sa, conf.fine_max_samples), segs_b, offs,
                             1.0, conf, F, np.random.default_rng(conf.seed), "F")
                sc = sv["coarse"]
                jb = int(np.argmax(sc))
                on = sc >= 0.8 * sc[jb]
                lo_, hi_ = jb, jb
                while lo_ > 0 and on[lo_ - 1]:
                    lo_ -= 1
                while hi_ < len(sc) - 1 and on[hi_ + 1]:
                    hi_ += 1
                em = epipolar_motion(sa, segs_b, 1.0, off_true, F, conf)
                r = {"status": "not run", "reason": "(score curve only)"} if gt_tracks or not with_sync else \
                    sync_pair(ta, tb, fa, fb, conf, F, ua, ub, names=(ca, cb))
                if r["status"] == "ok":
                    e0 = abs(r["beta_b"] - (t0b - t0a)) * max(fa, fb)
                    res = f"ok ({r['model']}) | {e0:.3f} | {abs(r['a'] / (fb / fa) - 1) * 100:.4f}"
                else:
                    res = f"failed: {r['reason'][:90]} | - | -"
                print(f"| {name} | {ca}__{cb} | {off_true:+.2f} | {speed:.1f} | {_covisible_s(vis, gt, ca, cb):.0f} | "
                      f"{have.mean():.0%} | {em['along_px_s']:.1f} / {em['across_px_s']:.2f} | {em['across_share']:.2f} | "
                      f"{sv['offset_s']:+.2f} | {sv['offset_s'] - off_true:+.2f} | "
                      f"{sv['peak_ratio']:.2f} | {sv['second_offset_s']:+.2f} | {offs[hi_] - offs[lo_]:.1f} | {res} | "
                      f"{time.process_time() - c0:.0f} |")
                sys.stdout.flush()


TWIN_FPS = [(15, 10), (30, 25), (29, 29), (20, 18), (15, 15), (20, 15), (25, 15), (10, 10), (20, 20)]


def run_proxies(conf: SyncConf) -> None:
    """Stand-ins for the twins while they are not generated: tests/unit/sync/synthetic_sync scenes
    (walkers on a ground plane, 0.5 px noise) at the twins' fps pairs, offsets up to ±125 s."""
    sys.path.insert(0, str(REPO / "tests" / "unit" / "sync"))
    from synthetic_sync import scene, two_cameras

    from webcam3d.camera import fundamental_from_cameras

    ca, cb = two_cameras()
    F = fundamental_from_cameras(ca, cb)
    print("\n## synthetic proxies (not the twins): twin fps pairs, 180 s, 0.5 px noise, offsets up to ±125 s")
    print("| fps a/b | offset s | objects (common+extra) | mode | status | model | beta err (frames fast) | alpha err % | "
          "pairs true/assoc | time s |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    offs = [-124.6, 87.31, 3.77, -45.5, 118.9, -0.41, 61.2, -101.7, 124.2]
    for n, ((fa, fb), off) in enumerate(zip(TWIN_FPS, offs)):
        for mode, nc, ne in (("static-F", 12, 4), ("traj", 4, 1)):
            ta, tb, _, _, truth = scene(seed=n, n_common=nc, n_extra=ne, fps_a=fa, fps_b=fb, offset_s=off, duration=180.0)
            t = time.perf_counter()
            r = sync_pair(ta, tb, fa, fb, conf, F if mode == "static-F" else None)
            dt = time.perf_counter() - t
            if r["status"] != "ok":
                print(f"| {fa}/{fb} | {off} | {nc}+{ne} | {mode} | failed | | | | | {dt:.1f} | {r['reason']}")
                continue
            f = ta.frame.to_numpy(float)
            err = np.abs((r["a"] - truth["a"]) * f + r["b"] - truth["b"])
            m = (truth["a"] * f + truth["b"] >= tb.frame.min()) & (truth["a"] * f + truth["b"] <= tb.frame.max())
            err = err[m].max() * max(fa, fb) / fb
            got = {(p["track_a"], p["track_b"]) for p in r["track_pairs"]}
            true = len(got & set(truth["common"]))
            print(f"| {fa}/{fb} | {off} | {nc}+{ne} | {mode} | ok | {r['model']} | {err:.3f} | "
                  f"{abs(r['a'] / truth['a'] - 1) * 100:.4f} | {true}/{len(got)} | {dt:.1f} |")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
