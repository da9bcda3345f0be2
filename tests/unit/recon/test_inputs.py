"""Loading a Problem from the upstream stages' files (calibration, matches, tracks, sync)."""

import numpy as np
import pandas as pd

from webcam3d import io
from webcam3d.recon.inputs import load_problem, static_tracks
from webcam3d.schemas import MATCHES, TRACKS

META = {n: {"width": 640, "height": 480, "fps": 25.0} for n in ("cam0", "cam1", "cam2")}


def _write_dataset(d, with_sync=True):
    io.write_json({"status": "ok", "f": 500.0, "cx": 320, "cy": 240, "k": 0.1}, d / "cams/cam0/calib_single.json")
    io.write_json({"status": "failed", "reason": "no lines"}, d / "cams/cam1/calib_single.json")
    io.write_json({"status": "ok", "f_a": 510.0, "f_b": 610.0, "k_a": 0.05, "k_b": -0.02}, d / "pairs/cam0__cam1/calib_two_view.json")
    # the same keypoint of cam0 matched to cam1 and cam2: one 3-view track
    m01 = pd.DataFrame({"xa": [10.0, 20.0], "ya": [11.0, 21.0], "xb": [30.0, 40.0], "yb": [31.0, 41.0], "score": [1.0, 1.0]})
    m02 = pd.DataFrame({"xa": [10.0], "ya": [11.0], "xb": [50.0], "yb": [51.0], "score": [1.0]})
    io.write_table(m01, d / "pairs/cam0__cam1/verified_sift_magsac.parquet", MATCHES)
    io.write_json({"status": "ok"}, d / "pairs/cam0__cam1/verified_sift_magsac.json")
    io.write_table(m02, d / "pairs/cam0__cam2/verified_sift_magsac.parquet", MATCHES)
    io.write_json({"status": "ok"}, d / "pairs/cam0__cam2/verified_sift_magsac.json")
    io.write_table(m02, d / "pairs/cam1__cam2/verified_sift_magsac.parquet", MATCHES)
    io.write_json({"status": "failed", "reason": "unreliable"}, d / "pairs/cam1__cam2/verified_sift_magsac.json")
    for n, tid in (("cam0", 3), ("cam1", 7), ("cam2", 9)):
        tr = pd.DataFrame({"track_id": tid, "frame": np.arange(5), "x": 1.0, "y": 2.0, "w": 1.0, "h": 1.0, "score": 1.0})
        io.write_table(tr, d / f"cams/{n}/tracks.parquet", TRACKS)
    io.write_json({"status": "ok", "associations": [[3, 7]]}, d / "pairs/cam0__cam1/sync.json")
    io.write_json({"status": "ok", "associations": [{"track_a": 3, "track_b": 9}]}, d / "pairs/cam0__cam2/sync.json")
    if with_sync:
        io.write_json({"reference": "cam0", "cameras": {"cam0": {"alpha": 0.04, "beta": 0.0},
                                                        "cam1": {"alpha": 0.05, "beta": 1.5}}}, d / "sync.json")


def test_load_problem(tmp_path):
    _write_dataset(tmp_path)
    p, notes = load_problem(tmp_path, META, "single", "magsac", ["sift", "learned"])
    assert p.names == ["cam0", "cam1", "cam2"] and p.ref == 0
    assert p.cams[0].intrinsics.f == 500 and p.cams[0].intrinsics.k == 0.1
    assert p.cams[1].intrinsics.f == 610  # single failed -> two-view
    assert p.cams[2].intrinsics.f == 0.8 * 640  # nothing -> generic guess
    assert (p.cams[1].alpha, p.cams[1].beta) == (0.05, 1.5)
    assert p.cams[2].alpha == 1 / 25.0 and any("cam2: no synchronisation" in n for n in notes)
    # static: track (10,11)-(30,31)-(50,51) over three cameras and (20,21)-(40,41); failed pair ignored
    sizes = sorted(np.bincount(p.static.point_id))
    assert sizes == [2, 3]
    # dynamic: tracks 3, 7, 9 are one object seen by three cameras
    assert len(np.unique(p.dynamic.object_id)) == 1 and len(p.dynamic) == 15
    p2, _ = load_problem(tmp_path, META, "two", "magsac", ["sift"])
    assert p2.cams[0].intrinsics.f == 510 and p2.cams[0].intrinsics.cx == 320


def test_static_tracks_drop_conflicts(tmp_path):
    m = pd.DataFrame({"xa": [10.0, 10.0], "ya": [11.0, 11.0], "xb": [30.0, 60.0], "yb": [31.0, 61.0], "score": [1.0, 1.0]})
    io.write_table(m, tmp_path / "pairs/cam0__cam1/verified_sift_ransac.parquet", MATCHES)
    notes = []
    st = static_tracks(tmp_path, ["cam0", "cam1"], ["sift"], "ransac", notes)
    assert len(st) == 0 and "dropped" in notes[0]


def test_missing_inputs_degrade(tmp_path):
    p, notes = load_problem(tmp_path, META, "single", "ransac", ["sift"])
    assert len(p.static) == 0 and len(p.dynamic) == 0 and len(notes) >= 3


def test_focal_sigma_from_calibration(tmp_path):
    """The calibration's reported focal sigma travels to the camera's prior; where none is
    reported (or the generic guess is used) the prior stays the config's f_prior_rel."""
    from webcam3d.recon.graph import BAOptions, build_graph
    from webcam3d.recon.problem import State
    import gtsam

    _write_dataset(tmp_path)
    io.write_json({"status": "ok", "f": 500.0, "f_std": 10.0, "cx": 320, "cy": 240, "k": 0.1},
                  tmp_path / "cams/cam0/calib_single.json")
    p, _ = load_problem(tmp_path, META, "single", "magsac", ["sift"])
    assert p.cams[0].f_sigma_rel == 10.0 / 500.0
    assert p.cams[1].f_sigma_rel is None and p.cams[2].f_sigma_rel is None  # two-view gave no f_b_std; guess
    for bad in (float("nan"), 0.0, None):
        io.write_json({"status": "ok", "f": 500.0, "f_std": bad, "cx": 320, "cy": 240, "k": 0.1},
                      tmp_path / "cams/cam0/calib_single.json")
        assert load_problem(tmp_path, META, "single", "magsac", ["sift"])[0].cams[0].f_sigma_rel is None
    # the prior factor on camera 0's intrinsics: sigma = 2 x 2 % of f; camera 2: 20 %
    from webcam3d.camera import Pose

    st = State(poses={0: Pose(), 2: Pose(np.eye(3), np.array([-1.0, 0, 0]))},
               intr={i: np.array(c.intrinsics.params) for i, c in enumerate(p.cams)},
               sync={i: (c.alpha, c.beta) for i, c in enumerate(p.cams)})
    for use, expect in ((True, 0.04), (False, 0.2)):
        G = build_graph(type(p)(p.cams, p.ref), st, BAOptions(use_static=False, use_dynamic=False,
                                                              f_prior_from_calibration=use), (0, 2, 1.0))
        sig = {}
        for i in range(G.graph.size()):
            f = G.graph.at(i)
            if isinstance(f, gtsam.PriorFactorVector):
                sig[gtsam.Symbol(f.keys()[0]).index()] = f.noiseModel().sigmas()[0]
        assert np.isclose(sig[0], expect * 500.0) and np.isclose(sig[2], 0.2 * 0.8 * 640)


def test_candidate_associations_only_when_accepted_by_cycles(tmp_path):
    """An ambiguous pair's candidate (sync_pair: status failed + `candidate`) gives dynamic
    observations only where the dataset sync.json lists it in pairs_accepted_by_cycles."""
    _write_dataset(tmp_path)
    io.write_json({"status": "failed", "reason": "ambiguous offset",
                   "candidate": {"status": "unreliable", "track_pairs": [{"track_a": 3, "track_b": 7}]}},
                  tmp_path / "pairs/cam0__cam1/sync.json")
    p, _ = load_problem(tmp_path, META, "single", "magsac", ["sift"])
    assert sorted(np.unique(p.dynamic.cam)) == [0, 2]  # cam0__cam1 not accepted: cam1's track unused
    sj = io.read_json(tmp_path / "sync.json") | {"pairs_accepted_by_cycles": ["cam0__cam1"]}
    io.write_json(sj, tmp_path / "sync.json")
    p, _ = load_problem(tmp_path, META, "single", "magsac", ["sift"])
    assert len(np.unique(p.dynamic.object_id)) == 1 and sorted(np.unique(p.dynamic.cam)) == [0, 1, 2]


def test_tracks_only_cameras_have_no_static_matches_or_image_calibration(tmp_path):
    """A camera without images: its pairs' matches are not read (even where files exist), and
    the notes say "no images (tracks only)" instead of a missing calibration."""
    _write_dataset(tmp_path)
    p, notes = load_problem(tmp_path, META, "single", "magsac", ["sift"], tracks_only=("cam2",))
    assert sorted(np.bincount(p.static.point_id)) == [2, 2]  # the cam0__cam2 match is not chained
    assert any(n.startswith("cam2: no images (tracks only), no calibration from images") for n in notes), notes
    assert any("cam0__cam2, cam1__cam2: no images (tracks only), no static matches" in n for n in notes), notes
    assert len(np.unique(p.dynamic.object_id)) == 1  # trajectories of every camera still count
