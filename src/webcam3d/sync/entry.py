"""File-level entries of the sync rules: one pair (main_pair) and one dataset (main_dataset)."""

from __future__ import annotations

import logging
from typing import NamedTuple

import pandas as pd

from webcam3d.sync.cameras import solve_cameras
from webcam3d.sync.conf import SyncConf
from webcam3d.sync.inputs import PairInputs, PathLike, pair_homography, pair_pixels
from webcam3d.sync.pair import sync_pair

log = logging.getLogger(__name__)


class PairResult(NamedTuple):
    """main_pair's result: the sync record and the two TRACKS tables in the pixels it was
    computed in (undistorted when record["pixels"] says so), for the figure."""

    record: dict
    tracks_a: pd.DataFrame
    tracks_b: pd.DataFrame


def main_pair(conf: dict | SyncConf, inputs: PairInputs, out_json: PathLike, names: tuple[str, str]) -> PairResult:
    """File-level entry of one pair: the input files (PairInputs) -> sync.json.

    The tracks are synchronised in the pixels and with the static F that pair_pixels chooses.
    With undistorted tracks, a homography fitted to the verified matches (pair_homography) gives
    the plane + parallax model (sync_pair's H_static)."""
    from webcam3d import io, schemas

    conf = conf if isinstance(conf, SyncConf) else SyncConf.from_dict(conf)
    ta = io.read_table(inputs.tracks_a, schemas.TRACKS)
    tb = io.read_table(inputs.tracks_b, schemas.TRACKS)
    ja, jb = io.read_json(inputs.camera_a), io.read_json(inputs.camera_b)
    fa, fb = float(ja["fps"]), float(jb["fps"])
    px = pair_pixels(inputs, ja, jb)
    H, h_note = pair_homography(inputs, px, conf)
    if px.undistort:
        ta = ta.assign(**dict(zip("xy", px.ia.undistort_pixels(ta[["x", "y"]].to_numpy(float)).T)))
        tb = tb.assign(**dict(zip("xy", px.ib.undistort_pixels(tb[["x", "y"]].to_numpy(float)).T)))
    log.info("sync %s__%s: %d + %d track rows, fps %.3f / %.3f, %s, %s, %s pixels", *names, len(ta), len(tb), fa, fb,
             px.note, h_note, "undistorted" if px.undistort else "distorted")
    rec = sync_pair(ta, tb, fa, fb, conf, F=px.F, names=names, H_static=H)
    rec |= {"static_F_note": px.note, "static_H_note": h_note, "pixels": "undistorted" if px.undistort else "distorted",
            "undistortion_source": px.source, "tracks_only": list(inputs.tracks_only)}
    io.write_json(rec, out_json)
    return PairResult(rec, ta, tb)


def main_dataset(pair_jsons: list, camera_jsons: dict, cameras: list[str], out_json,
                 max_residual_frames: float = 2.0, cycle_tol_frames: float = 2.0) -> dict:
    """File-level entry of a dataset: pair sync.json files -> one mapping per camera (solve_cameras;
    candidate edges of ambiguous pairs count only when they close cycles within cycle_tol_frames)."""
    from webcam3d import io

    fps = {c: float(io.read_json(camera_jsons[c])["fps"]) for c in cameras}
    pairs = {}
    for p in pair_jsons:
        r = io.read_json(p)
        pairs[(r["camera_a"], r["camera_b"])] = r
    out = solve_cameras(cameras, fps, pairs, max_residual_frames, cycle_tol_frames)
    if out["pairs_accepted_by_cycles"]:
        log.info("sync: candidate edges accepted by cycle consistency: %s", ", ".join(out["pairs_accepted_by_cycles"]))
    io.write_json(out, out_json)
    return out
