"""Assemble a reconstruction `Problem` from the upstream stages' files.

Reads, per dataset directory `results/{ds}/`:
- cams/{cam}/calib_single.json (status, f, cx, cy, k) and pairs/{a}__{b}/calib_two_view.json
  (status, f_a, f_b, k_a, k_b): initial intrinsics for init `single` or `two`;
- pairs/{a}__{b}/verified_{matcher}_{estimator}.parquet (+ .json with status): static matches,
  chained into multi-view tracks;
- cams/{cam}/tracks.parquet: 2D trajectories; sync.json (per camera alpha, beta on the
  reference clock) and pairs/{a}__{b}/sync.json (associated track pairs): dynamic observations.
Missing or failed inputs degrade to what is available; every fallback is listed in `notes`.
Cameras that supply only tracks (`tracks_only`) have no calibration or static matches from
images; the notes say so (webcam3d.sources.NO_IMAGES).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from webcam3d import io
from webcam3d.camera import Intrinsics
from webcam3d.recon.problem import CameraInit, DynamicObs, Problem, StaticObs
from webcam3d.schemas import MATCHES, TRACKS
from webcam3d.sources import NO_IMAGES


def pair_id(a: str, b: str) -> str:
    return f"{a}__{b}" if a < b else f"{b}__{a}"


class UnionFind:
    def __init__(self):
        self.parent: dict = {}

    def find(self, x):
        self.parent.setdefault(x, x)
        while self.parent[x] != x:
            self.parent[x] = self.parent[self.parent[x]]
            x = self.parent[x]
        return x

    def union(self, a, b):
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[max(ra, rb)] = min(ra, rb)


def _ok(rec: dict | None) -> bool:
    return bool(rec) and rec.get("status", "ok") == "ok"


def _positive(x) -> bool:
    """A usable reported sigma: a finite number > 0 (records write NaN as null)."""
    return isinstance(x, (int, float)) and np.isfinite(x) and x > 0


def _read_json_opt(path: Path) -> dict | None:
    return io.read_json(path) if path.is_file() else None


def initial_intrinsics(ds_dir: Path, names: list[str], meta: dict[str, dict], init: str,
                       notes: list[str], sigmas: dict[str, float] | None = None,
                       tracks_only: tuple[str, ...] = ()) -> dict[str, Intrinsics]:
    """Per camera initial SIMPLE_DIVISION intrinsics from the single- or two-view calibration,
    falling back to the other one, then to a generic guess (f = 0.8 * max(w, h), k = 0).

    sigmas, if given, receives per camera the focal's relative 1-sigma that the chosen
    calibration reports (f_std / f; two-view: f_a_std or f_b_std), where it reports one."""
    single = {n: _read_json_opt(ds_dir / "cams" / n / "calib_single.json") for n in names}
    two: dict[str, list[tuple[float, float]]] = {n: [] for n in names}
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            lo, hi = sorted((a, b))
            rec = _read_json_opt(ds_dir / "pairs" / pair_id(a, b) / "calib_two_view.json")
            if _ok(rec) and rec.get("f_a") and rec.get("f_b"):
                two[lo].append((float(rec["f_a"]), float(rec.get("k_a", 0.0)), rec.get("f_a_std")))
                two[hi].append((float(rec["f_b"]), float(rec.get("k_b", 0.0)), rec.get("f_b_std")))
    out = {}
    for n in names:
        w, h = int(meta[n]["width"]), int(meta[n]["height"])
        s = single[n]
        from_single = (float(s["f"]), float(s.get("cx", w / 2)), float(s.get("cy", h / 2)), float(s.get("k", 0.0))) \
            if _ok(s) and s.get("f") else None
        from_two = (float(np.median([f for f, _, _ in two[n]])), w / 2, h / 2, float(np.median([k for _, k, _ in two[n]]))) \
            if two[n] else None
        first, second = (from_single, from_two) if init == "single" else (from_two, from_single)
        val = first or second
        if first is None:
            what = f"{NO_IMAGES}, no calibration from images" if n in tracks_only else f"no {init}-view calibration"
            notes.append(f"{n}: {what}, " + ("used the other one" if second else "generic guess"))
        if val is None:
            val = (0.8 * max(w, h), w / 2, h / 2, 0.0)
        out[n] = Intrinsics(w, h, *val)
        if sigmas is not None and val is not None:
            if val is from_single and _positive(s.get("f_std")):
                sigmas[n] = float(s["f_std"]) / val[0]
            elif val is from_two and all(_positive(sd) for _, _, sd in two[n]):
                sigmas[n] = float(np.median([sd for _, _, sd in two[n]])) / val[0]
    return out


def read_sync(ds_dir: Path, names: list[str], fps: dict[str, float], notes: list[str]) -> tuple[dict, str]:
    """({camera: (alpha, beta)}, reference camera) from sync.json; identity sync if absent."""
    rec = _read_json_opt(ds_dir / "sync.json")
    cams = {}
    ref = None
    if rec is not None:
        table = rec.get("cameras", rec)
        for n in names:
            r = table.get(n) if isinstance(table, dict) else None
            if isinstance(r, dict) and r.get("alpha") is not None and r.get("beta") is not None:
                cams[n] = (float(r["alpha"]), float(r["beta"]))
        ref = rec.get("reference") or rec.get("ref")
    if ref not in names:
        ref = next((n for n in names if n in cams and abs(cams[n][1]) < 1e-12), names[0])
    for n in names:
        if n not in cams:
            notes.append(f"{n}: no synchronisation, assumed frame-0 aligned at nominal fps")
            cams[n] = (1.0 / fps[n], 0.0)
    return cams, ref


def static_tracks(ds_dir: Path, names: list[str], matchers: list[str], estimator: str, notes: list[str],
                  decimals: int = 1, tracks_only: tuple[str, ...] = ()) -> StaticObs:
    """Chain pairwise verified matches into multi-view tracks (keypoints identified by their
    rounded coordinates); tracks seen twice in one camera are dropped. Pairs with a camera in
    tracks_only (no images) have no static matches."""
    uf = UnionFind()
    nodes: dict[tuple[int, float, float], np.ndarray] = {}
    idx = {n: i for i, n in enumerate(names)}
    skipped = []
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            lo, hi = sorted((a, b))
            if a in tracks_only or b in tracks_only:
                skipped.append(pair_id(a, b))
                continue
            for m in matchers:
                base = ds_dir / "pairs" / pair_id(a, b) / f"verified_{m}_{estimator}"
                status = _read_json_opt(base.with_suffix(".json"))
                if not base.with_suffix(".parquet").is_file() or (status is not None and not _ok(status)):
                    continue
                df = io.read_table(base.with_suffix(".parquet"), MATCHES)
                for xa, ya, xb, yb in df[["xa", "ya", "xb", "yb"]].to_numpy(float):
                    na = (idx[lo], round(xa, decimals), round(ya, decimals), m)
                    nb = (idx[hi], round(xb, decimals), round(yb, decimals), m)
                    nodes.setdefault(na, np.array([xa, ya]))
                    nodes.setdefault(nb, np.array([xb, yb]))
                    uf.union(na, nb)
    if skipped:
        notes.append(f"{', '.join(skipped)}: {NO_IMAGES}, no static matches")
    if not nodes:
        notes.append(f"no verified matches for estimator {estimator}")
        return StaticObs.empty()
    comp: dict = {}
    for node in nodes:
        comp.setdefault(uf.find(node), []).append(node)
    pid, cam, uv = [], [], []
    dropped = 0
    for k, members in enumerate(comp.values()):
        cams = [m[0] for m in members]
        if len(set(cams)) != len(cams):
            dropped += 1
            continue
        for m in members:
            pid.append(k)
            cam.append(m[0])
            uv.append(nodes[m])
    if dropped:
        notes.append(f"{dropped} static tracks dropped (two keypoints in one camera)")
    _, pid = np.unique(np.array(pid), return_inverse=True)
    return StaticObs(pid.astype(np.int64), np.array(cam, np.int64), np.array(uv).reshape(-1, 2))


def _associations(rec: dict) -> list[tuple[int, int]]:
    """Associated track pairs (track of a, track of b) from a per-pair sync.json."""
    for key in ("associations", "track_pairs", "tracks", "pairs", "matches"):
        val = rec.get(key)
        if isinstance(val, list):
            out = []
            for it in val:
                if isinstance(it, dict):
                    a = it.get("track_a", it.get("a"))
                    b = it.get("track_b", it.get("b"))
                else:
                    a, b = it[0], it[1]
                if a is not None and b is not None:
                    out.append((int(a), int(b)))
            return out
    return []


def dynamic_observations(ds_dir: Path, names: list[str], notes: list[str],
                         tracks: dict[str, pd.DataFrame] | None = None) -> DynamicObs:
    """Observations of objects associated across cameras (union of the pairwise track pairs)."""
    idx = {n: i for i, n in enumerate(names)}
    if tracks is None:
        tracks = {}
        for n in names:
            p = ds_dir / "cams" / n / "tracks.parquet"
            if p.is_file():
                tracks[n] = io.read_table(p, TRACKS)
    uf = UnionFind()
    # an ambiguous pair's candidate counts where the dataset's joint solve accepted it by cycle
    # consistency (webcam3d.sync.solve_cameras)
    accepted = set((_read_json_opt(ds_dir / "sync.json") or {}).get("pairs_accepted_by_cycles") or [])
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            lo, hi = sorted((a, b))
            rec = _read_json_opt(ds_dir / "pairs" / pair_id(a, b) / "sync.json")
            if rec is not None and pair_id(a, b) in accepted and isinstance(rec.get("candidate"), dict):
                rec = rec["candidate"]
            if rec is None or rec.get("status", "ok") == "failed":
                continue
            for ta, tb in _associations(rec):
                uf.union((idx[lo], ta), (idx[hi], tb))
    comps: dict = {}
    for node in list(uf.parent):
        comps.setdefault(uf.find(node), []).append(node)
    objs = [sorted(m) for m in comps.values() if len({c for c, _ in m}) >= 2]
    if not objs:
        notes.append("no associated trajectories")
        return DynamicObs.empty()
    o_l, c_l, f_l, uv_l = [], [], [], []
    for oid, members in enumerate(objs):
        for c, tid in members:
            df = tracks.get(names[c])
            if df is None:
                continue
            d = df[df.track_id == tid]
            o_l.append(np.full(len(d), oid))
            c_l.append(np.full(len(d), c))
            f_l.append(d.frame.to_numpy(float))
            uv_l.append(d[["x", "y"]].to_numpy(float))
    return DynamicObs(np.concatenate(o_l).astype(np.int64), np.concatenate(c_l).astype(np.int64),
                      np.concatenate(f_l), np.concatenate(uv_l))


def load_problem(ds_dir: str | Path, meta: dict[str, dict], init: str, estimator: str,
                 matchers: list[str], prior: dict[str, str] | None = None,
                 tracks_only: tuple[str, ...] = ()) -> tuple[Problem, list[str]]:
    """Problem for variant (init, estimator) of the dataset in ds_dir; meta: per camera
    width, height, fps; tracks_only: cameras without images. Returns (problem, notes on
    fallbacks)."""
    ds_dir = Path(ds_dir)
    names = sorted(meta)
    notes: list[str] = []
    sig: dict[str, float] = {}
    intr = initial_intrinsics(ds_dir, names, meta, init, notes, sig, tracks_only)
    fps = {n: float(meta[n]["fps"]) for n in names}
    sync, ref = read_sync(ds_dir, names, fps, notes)
    cams = [CameraInit(n, intr[n], fps[n], sync[n][0], sync[n][1], (prior or {}).get(n, "weak"), sig.get(n))
            for n in names]
    problem = Problem(cams, names.index(ref), static_tracks(ds_dir, names, matchers, estimator, notes,
                                                            tracks_only=tracks_only),
                      dynamic_observations(ds_dir, names, notes))
    return problem, notes
