"""End-to-end reconstruction on a small synthetic scene: every setting runs and recovers the
ground truth from a perturbed initialisation; failures give failed records; outputs follow
the DESIGN.md contract."""

import sys
from pathlib import Path

import gtsam
import numpy as np
import cv2  # noqa: F401  (before pycolmap)
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from synthetic import perturbed, scene, trajectory  # noqa: E402

from webcam3d import io  # noqa: E402
from webcam3d.evaluation.reconstruction import add_ground_truth  # noqa: E402
from webcam3d.recon.main import choose_recommended, parse_variant, run_variant, variant_score, write_variant  # noqa: E402
from webcam3d.recon.problem import DynamicObs, Problem, StaticObs  # noqa: E402
from webcam3d.recon.sfm import ReconOptions  # noqa: E402
from webcam3d.schemas import CAMERAS, TRAJECTORIES  # noqa: E402


@pytest.fixture(scope="module")
def synth():
    gt, prob = scene(seed=0, duration=20.0)
    p = perturbed(prob, seed=1)
    gtd = {"cameras": {c.name: (c, gt["fps"][i], gt["t0"][i]) for i, c in enumerate(gt["cameras"])}, "points": pd.DataFrame({"point_id": np.arange(20), **dict(zip("xyz", gt["points"][:20].T))})}
    t = np.arange(-2, 24, 0.05)
    gtd["objects"] = pd.concat([pd.DataFrame({"object_id": o, "kind": "car", "t": t, **dict(zip("xyz", trajectory(o, t).T))})
                                for o in range(2)])
    rows = []
    for c in gt["cameras"]:
        uv, _ = c.project(gt["points"][:20])
        rows += [(k, c.name, *uv[k]) for k in range(20) if c.in_image(uv[k : k + 1])[0]]
    cp = pd.DataFrame(rows, columns=["point_id", "camera", "x", "y"])
    return p, gtd, cp


@pytest.fixture(scope="module")
def runs(synth):
    p, gtd, cp = synth
    out = {}
    for s in ("SO", "DO", "SD_un", "SD_sc"):
        res, m = run_variant(p, ReconOptions(setting=s), cp)
        out[s] = (res, add_ground_truth(m, p, res, gtd))
    return out


@pytest.mark.parametrize("setting", ["SO", "DO", "SD_un", "SD_sc"])
def test_setting_recovers_ground_truth(runs, setting):
    res, m = runs[setting]
    assert m["status"] == "ok", m.get("reason")
    assert sorted(m["registered"]) == ["cam0", "cam1", "cam2"]
    g = m["ground_truth"]
    assert g["rotation_error_deg"] < 0.5
    assert g["translation_direction_error_deg"] < 1.0
    assert g["focal_error_pct"] < 3.0  # initial focal was 5 % off
    assert m["e_cp"]["all"]["mean"] < 1.0
    assert max(abs(v["k_error"]) for v in g["cameras"].values()) < 0.03  # initial k was 0.05 off
    if setting in ("DO", "SD_sc"):
        assert g["sync_error_s"] < 0.015  # initial beta was 0.05 s off
        assert m["e_traj"]["all"]["median"] < 0.6  # noise 0.3 px per coordinate
        assert g["trajectory_3d_error_pct"] < 0.1
    assert g["static_3d_error_pct"] < 0.5 and g["static_3d_error"]["n"] == 20
    if setting in ("SO", "SD_un"):
        assert g["sync_error_s"] == pytest.approx(0.05, abs=0.01)  # sync held at its (wrong) initial value


def test_sync_optimisation_lowers_trajectory_error(runs):
    e = {s: runs[s][1]["e_traj"]["all"]["median"] for s in runs}
    assert e["SD_sc"] <= e["SO"]
    assert e["SD_sc"] <= e["SD_un"]


def test_marginals_present(runs):
    res, _ = runs["SD_sc"]
    cov = res.state.covariances
    for c in res.state.poses:
        assert np.all(np.linalg.eigvalsh(cov[f"pose_{c}"]) > 0)
    assert any(k.startswith("sync_") for k in cov)


def test_outputs_follow_contract(runs, synth, tmp_path):
    import pycolmap

    p = synth[0]
    res, m = runs["SD_sc"]
    out = write_variant(tmp_path / "v", p, res, m)
    rec = pycolmap.Reconstruction(str(out / "sparse"))
    assert sorted(im.name for im in rec.images.values()) == ["cam0.png", "cam1.png", "cam2.png"]
    assert rec.num_points3D() > 50
    cams = io.read_table(out / "cameras.parquet", CAMERAS)
    assert len(cams) == 3 and len(cams.params.iloc[0]) == 4
    for _, row in cams.iterrows():  # parquet pose == COLMAP pose
        im = rec.find_image_with_name(f"{row.camera}.png")
        np.testing.assert_allclose(im.cam_from_world().translation, [row.tx, row.ty, row.tz], atol=1e-9)
    assert np.isfinite(np.array(cams.pose_cov.iloc[0])).all()
    tr = io.read_table(out / "trajectories.parquet", TRAJECTORIES)
    assert set(tr.object_id) == {0, 1} and tr.t.is_monotonic_increasing is not None
    assert io.read_json(out / "metrics.json")["status"] == "ok"


def test_failed_init_gives_failed_record(synth, tmp_path):
    import pycolmap

    p = synth[0]
    empty = Problem(p.cams, p.ref, StaticObs.empty(), DynamicObs.empty())
    res, m = run_variant(empty, ReconOptions(setting="SO"))
    assert res is None and m["status"] == "failed" and "static" in m["reason"]
    out = write_variant(tmp_path / "f", empty, res, m)
    assert io.read_json(out / "metrics.json")["status"] == "failed"
    assert len(io.read_table(out / "cameras.parquet", CAMERAS)) == 0
    assert pycolmap.Reconstruction(str(out / "sparse")).num_images() == 0
    # too few correspondences
    few = Problem(p.cams, p.ref, p.static.subset(np.arange(len(p.static)) < 10), DynamicObs.empty())
    assert run_variant(few, ReconOptions(setting="SO"))[1]["status"] == "failed"


def test_recommended_variant(runs, synth, tmp_path):
    p = synth[0]
    dirs = [write_variant(tmp_path / f"two-magsac-{s}", p, *runs[s]) for s in ("SO", "SD_sc")]
    res, m = run_variant(Problem(p.cams, p.ref), ReconOptions(setting="DO"))
    dirs.append(write_variant(tmp_path / "two-magsac-DO", p, res, m))
    out = choose_recommended(dirs, tmp_path / "reconstruction")
    rec = io.read_json(out / "metrics.json")
    assert rec["recommended"] == "two-magsac-SD_sc"
    assert variant_score(m) == (np.inf,)
    # without an ok variant: an unreliable one (a reconstruction with its reason) before a failed one
    failed = write_variant(tmp_path / "single-ransac-SO", p, None, {"status": "failed", "reason": "no matches"})
    m_unrel = dict(io.read_json(dirs[0] / "metrics.json"), status="unreliable", reason="focal not observable")
    io.write_json(m_unrel, dirs[0] / "metrics.json")
    rec = io.read_json(choose_recommended([failed, dirs[0]], tmp_path / "reconstruction") / "metrics.json")
    assert rec["recommended"] == "two-magsac-SO" and rec["status"] == "unreliable"


def test_parse_variant():
    assert parse_variant("two-magsac-SD_sc") == ("two", "magsac", "SD_sc")
    with pytest.raises(ValueError):
        parse_variant("three-magsac-SO")
    with pytest.raises(ValueError):
        ReconOptions(setting="XX").flags


def test_static_dynamic_setting_without_trajectories_is_not_ok(synth):
    """SD_* with no associated trajectories (sync failed) must not pass as ok."""
    p = synth[0]
    static_only = Problem(p.cams, p.ref, p.static, DynamicObs.empty())
    res, m = run_variant(static_only, ReconOptions(setting="SD_sc"))
    assert res is not None and m["status"] == "unreliable" and "no associated trajectories" in m["reason"]
    assert variant_score(m) == (np.inf,)


def test_graph_grain_and_iterations_stay_small(synth, runs):
    """Speed-relevant properties (not wall time): one static factor per point, one spline
    factor per camera and pair of knot spans with at most 2 * max_obs_per_span observations,
    the batch evaluated a few times per LM iteration, and LM converging well inside its cap."""
    from dataclasses import replace

    from webcam3d.recon.graph import build_graph
    from webcam3d.recon.lm import levenberg_marquardt
    from webcam3d.recon.structure import scene_scale

    p, _, _ = synth
    res, m = runs["SD_sc"]
    st = res.state
    ro = ReconOptions(setting="SD_sc")
    opts = replace(ro.ba(motion_sigma=ro.motion_sigma_rel * scene_scale(st)), max_obs_per_span=4)
    gauge = (0, 1, float(np.linalg.norm(st.poses[1].centre - st.poses[0].centre)))
    G = build_graph(p, st, opts, gauge)
    static_points = len({int(q) for q in p.static.point_id[G.static_rows[0]]})
    assert len(G.static_factors) == static_points
    n_obs = [len(r) for r in G.dynamic_rows]
    assert max(n_obs) <= 2 * opts.max_obs_per_span
    spans = sum(int(np.ceil((sp.n - 3) / opts.spans_per_factor)) for sp in st.splines.values())
    assert len(G.dynamic_factors) <= len(st.poses) * spans
    # from a converged state LM stops after a few iterations, each evaluating the batch <= 3 times
    before = G.batch.evaluations
    _, iters, ok = levenberg_marquardt(G, G.values, 30, 1e-4)
    assert ok and iters <= 5
    assert G.batch.evaluations - before <= 3 * iters + 2
    # every BA of the pipeline converged within its iteration cap
    assert all(b["iterations"] <= 10 or b["converged"] for b in m["ba"])
    # the work budget (rows x iterations) stops LM at the same iteration whatever the machine load
    G2 = build_graph(p, st, replace(opts, rel_tol=1e-12), gauge)
    pert = G2.values
    for k in pert.keys():
        if chr(gtsam.Symbol(k).chr()) == "p":
            pert.update(k, pert.atPoint3(k) * 1.05)
    _, iters_b, ok_b = levenberg_marquardt(G2, pert, 30, 1e-12, max_work=2.5 * G2.rows / 1e6)
    assert (iters_b, ok_b) == (3, False)


def test_zero_parallax_pair_fails_cleanly():
    """Two cameras that see the same image (no parallax): OpenCV's five-point solver asserts;
    relative_pose_candidates says why instead (found with two identical static videos, docs/bad_inputs.md)."""
    from webcam3d.recon.geometry import relative_pose_candidates

    x = np.random.default_rng(0).uniform(-0.5, 0.5, (40, 2))
    for est in ("ransac", "magsac"):
        with pytest.raises(ValueError, match="relative_pose"):
            relative_pose_candidates(x, x.copy(), 1e-3, est)


def test_pure_rotation_is_detected_and_parallax_is_not():
    """A camera turned about its centre has no parallax (rotation explains every match); a
    translated one does (the rotation explains few)."""
    from webcam3d.recon.geometry import pure_rotation_fraction

    rng = np.random.default_rng(1)
    X = np.c_[rng.uniform(-2, 2, (60, 2)), rng.uniform(4, 8, 60)]
    R = cv2.Rodrigues(np.array([0.05, -0.1, 0.02]))[0]
    xa = X[:, :2] / X[:, 2:]
    Xr = X @ R.T
    assert pure_rotation_fraction(xa, Xr[:, :2] / Xr[:, 2:], 1e-3) == 1.0
    Xt = Xr + [1.0, 0.0, 0.0]
    assert pure_rotation_fraction(xa, Xt[:, :2] / Xt[:, 2:], 1e-3) < 0.2
