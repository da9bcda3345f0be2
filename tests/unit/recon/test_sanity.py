"""Two-view initialisation under the mirror-image ambiguity and the sanity checks that keep a
broken reconstruction from passing as ok."""

import numpy as np
import cv2  # noqa: F401  (before pycolmap)
import pytest

from webcam3d.camera import Camera, Intrinsics, Pose
from webcam3d.recon import metrics as ev
from webcam3d.recon import geometry as geo
from webcam3d.recon.problem import CameraInit, Problem, State, StaticObs
from webcam3d.recon.sfm import InitError, ReconOptions, Tracks2D, initialise


def rot_err(A, B) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(A.T @ B) - 1) / 2, -1, 1))))


def facing_pair(seed: int, height_spread: float = 0.2):
    """Two cameras 1.7 km apart looking at each other from 12 and 22 m, points between them
    in a thin layer through both centres (ships on a sea seen from near water level): the
    points lie close to one plane through the baseline, where a mirror-image relative pose
    fits the epipolar geometry almost as well as the true one."""
    rng = np.random.default_rng(seed)
    intr = Intrinsics(1280, 720, 1000, 640, 360, 0.0)
    ca = Camera("cam0", intr, Pose.look_at((0, -30, 12), (1600, 560, 10)))
    cb = Camera("cam1", intr, Pose.look_at((1600, 560, 22), (0, -30, 10)))
    n = 400
    s = rng.uniform(0.05, 0.95, n)
    P = np.array([0, -30, 0.0]) + s[:, None] * np.array([1600, 590, 0]) + np.column_stack(
        [rng.normal(0, 60, n), rng.normal(0, 60, n), 12 + 10 * s + rng.uniform(-height_spread, height_spread, n)])
    ua, _ = ca.project(P)
    ub, _ = cb.project(P)
    ok = ca.in_image(ua) & cb.in_image(ub)
    ua = ua[ok] + rng.normal(0, 0.5, (ok.sum(), 2))
    ub = ub[ok] + rng.normal(0, 0.5, (ok.sum(), 2))
    guess = Intrinsics(1280, 720, 1050, 640, 360, 0.0)  # 5 % focal error, as from a calibration
    ids = np.flatnonzero(ok)
    static = StaticObs(np.concatenate([ids, ids]), np.repeat([0, 1], len(ids)), np.concatenate([ua, ub]))
    problem = Problem([CameraInit("cam0", guess, 25.0, 0.04, 0.0), CameraInit("cam1", guess, 25.0, 0.04, 0.0)], 0, static)
    return problem, cb.pose.R @ ca.pose.R.T


@pytest.mark.parametrize("seed", [2, 3])
def test_initialise_rejects_the_mirror_image_pose(seed):
    """On these seeds the essential matrix RANSAC returns decomposes (with OpenCV's
    cheirality test) into the mirror-image pose, 180 degrees off; trying the mirrored starts
    and choosing by cheirality recovers the true one."""
    problem, R_true = facing_pair(seed)
    opts = ReconOptions(setting="SO")
    state, _, info = initialise(problem, Tracks2D(problem, opts.interp_max_gap_s), opts)
    assert rot_err(R_true, state.poses[1].R) < 1.0
    chosen = [c for c in info["initial_candidates"] if c["chosen"]][0]
    assert chosen["cheirality"] > 0.95
    # a rival that fits nearly as well exists, but with far fewer points in front of both cameras
    assert any(c["cheirality"] < 0.7 and c["sampson_median_px"] < 1.25 * chosen["sampson_median_px"] + 0.2
               for c in info["initial_candidates"] if not c["chosen"])
    assert "ambiguous" not in info


def test_relative_pose_candidates_contains_truth_and_is_sign_consistent():
    problem, R_true = facing_pair(2)
    st = problem.static
    xa = geo.to_normalized(np.array(problem.cams[0].intrinsics.params), st.uv[st.cam == 0])
    xb = geo.to_normalized(np.array(problem.cams[1].intrinsics.params), st.uv[st.cam == 1])
    cands, inl = geo.relative_pose_candidates(xa, xb, 2.0 / 1050)
    assert inl.shape == (len(xa),) and len(cands) >= 4
    assert all(abs(np.linalg.norm(c["pose"].t) - 1) < 1e-9 for c in cands)
    best = cands[0]
    assert rot_err(R_true, best["pose"].R) < 1.0 and best["cheirality"] > 0.95
    # the same rotation with -t puts the points behind: cheirality fractions of the pair add to ~1 or less
    flipped = Pose(best["pose"].R, -best["pose"].t)
    assert geo.cheirality_fraction(flipped, xa, xb) < 0.05
    with pytest.raises(ValueError):
        geo.relative_pose_candidates(xa[:5], xb[:5], 1e-3)


def _cand(R, t, med, front):
    return {"pose": Pose(R, np.asarray(t, float)), "sampson_median": med, "cheirality": front, "inliers": 100}


def test_choose_relative_pose_flags_equal_rivals():
    I = np.eye(3)
    Rz = np.diag([-1.0, -1.0, 1.0])
    good = _cand(I, [1, 0, 0], 1e-3, 0.99)
    # the mirror fits as well and has as many points in front: ambiguous
    chosen, rival = geo.choose_relative_pose([good, _cand(Rz, [1, 0, 0], 1e-3, 0.98)])
    assert chosen is good and rival is not None
    # the mirror fits as well but puts many points behind a camera: not a rival
    chosen, rival = geo.choose_relative_pose([_cand(Rz, [1, 0, 0], 0.9e-3, 0.6), good])
    assert chosen is good and rival is None
    # a pose that fits much worse never wins, whatever its cheirality
    chosen, rival = geo.choose_relative_pose([_cand(Rz, [1, 0, 0], 5e-3, 1.0), good])
    assert chosen is good and rival is None
    # the same pose twice (within the distinct angle) is no rival
    chosen, rival = geo.choose_relative_pose([good, _cand(I, [1, 0.01, 0], 1e-3, 0.99)])
    assert rival is None


def test_sanity_reasons():
    ok = {"e_cp": {"all": {"mean": 0.5}}, "e_traj": {"all": {"median": 0.7}}}
    args = (10.0, 5.0, 0.9, 1e4)
    assert ev.sanity(ok, {"static": 1.0, "dynamic": 1.0}, 0.8, *args) == []
    bad = {"e_cp": {"all": {"mean": 2.8e6}}, "e_traj": {"all": {"median": 40.0}}}
    why = ev.sanity(bad, {"static": 0.5, "dynamic": float("nan")}, 5e5, *args)
    assert len(why) == 4
    assert "control-point" in why[0] and "trajectory" in why[1] and "static" in why[2] and "scale" in why[3]
    # nothing measured: nothing to object to
    assert ev.sanity({"e_cp": None, "e_traj": None}, {"static": float("nan"), "dynamic": float("nan")},
                     float("nan"), *args) == []


def test_front_fraction_and_scene_ratio():
    P = {i: np.array([x, 0.0, 10.0]) for i, x in enumerate(range(-2, 3))}
    a, b = Pose(), Pose(np.eye(3), np.array([-1.0, 0, 0]))
    st = StaticObs(np.repeat(np.arange(5), 2), np.tile([0, 1], 5), np.zeros((10, 2)))
    prob = Problem([CameraInit("a", Intrinsics(100, 100, 100, 50, 50, 0), 1, 1, 0),
                    CameraInit("b", Intrinsics(100, 100, 100, 50, 50, 0), 1, 1, 0)], 0, st)
    state = State(poses={0: a, 1: b}, points=dict(P), static_inlier=np.ones(10, bool))
    assert ev.front_fraction(prob, state)["static"] == 1.0
    assert 9 < ev.scene_baseline_ratio(state) < 11
    # camera b turned around: every point is behind it
    state.poses[1] = Pose(np.diag([-1.0, 1.0, -1.0]), np.array([1.0, 0, 0]))
    assert ev.front_fraction(prob, state)["static"] == pytest.approx(0.5)


def test_broken_reconstruction_is_not_ok():
    """A variant whose reconstruction puts the structure behind the cameras is failed with
    the reason, and cannot be recommended."""
    from webcam3d.recon.main import run_variant, variant_score

    problem, _ = facing_pair(2)
    # cameras facing each other have (nearly) coplanar principal axes, so their focal is not
    # observable and the focal probe (plane_prior) would rightly mark the variant unreliable;
    # this test is about the scale sanity check, so the probe is off (and so is the check of the
    # focal's marginal sigma, 20 % here: only the prior holds it)
    m_ok = run_variant(problem, ReconOptions(setting="SO", sanity_max_scene_baseline=1e4, plane_prior=False,
                                             sanity_max_focal_sigma_rel=1.0))[1]
    assert m_ok["status"] == "ok", m_ok.get("reason")
    m_bad = run_variant(problem, ReconOptions(setting="SO", sanity_max_scene_baseline=0.01, plane_prior=False,
                                              sanity_max_focal_sigma_rel=1.0))[1]
    assert m_bad["status"] == "failed" and "degenerate scale" in m_bad["reason"]
    assert variant_score(m_bad) == (np.inf,)
    with pytest.raises(InitError):
        initialise(Problem(problem.cams, 0), Tracks2D(Problem(problem.cams, 0), 0.25), ReconOptions(setting="SO"))


def test_wrongly_associated_object_is_dropped():
    """A wrongly associated 'object' (object 0's tracks, but half a second apart in cams 1
    and 2: another pedestrian walking the same path) is dropped; the true objects stay."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from synthetic import scene

    from webcam3d.recon.main import run_variant
    from webcam3d.recon.problem import DynamicObs

    _, prob = scene(seed=0, duration=12.0, nobj=2)
    d = prob.dynamic
    w = d.object_id == 0
    fps = np.array([c.fps for c in prob.cams])
    fake = DynamicObs(np.full(w.sum(), 7), d.cam[w], d.frame[w] + 0.5 * np.where(d.cam[w] == 0, 0, fps[d.cam[w]]), d.uv[w])
    dyn = DynamicObs(*(np.concatenate([getattr(d, k), getattr(fake, k)]) for k in ("object_id", "cam", "frame", "uv")))
    p = Problem(prob.cams, prob.ref, prob.static, dyn)
    res, m = run_variant(p, ReconOptions(setting="SO"))
    assert m["status"] == "ok", m["reason"]
    assert res.info["objects_dropped"] == [7]
    assert 7 not in set(res.state.spline_object.values())
    assert {0, 1} <= set(res.state.spline_object.values())
    # the check can be switched off
    res, _ = run_variant(p, ReconOptions(setting="SO", object_min_inlier_frac=0.0))
    assert res.info["objects_dropped"] == [] and 7 in set(res.state.spline_object.values())


@pytest.mark.parametrize("seed", [0, 1])
def test_points_on_a_ground_plane_give_the_true_pose(seed):
    """Pedestrians' centres on one plane: the essential matrix RANSAC returns decomposes into
    a pose 123 degrees off (OpenCV's recoverPose); the homography's decompositions, refined
    and chosen by fit and cheirality, give the true one."""
    rng = np.random.default_rng(seed)
    intr = Intrinsics(1280, 720, 1000, 640, 360, 0.0)
    ca = Camera("a", intr, Pose.look_at((-40, -60, 25), (0, 0, 0)))
    cb = Camera("b", intr, Pose.look_at((30, -70, 15), (5, 0, 0)))
    P = np.column_stack([rng.uniform(-30, 30, 600), rng.uniform(-25, 25, 600), np.full(600, 0.9)])
    ua, _ = ca.project(P)
    ub, _ = cb.project(P)
    ok = ca.in_image(ua) & cb.in_image(ub)
    K = np.array(intr.params)
    xa = geo.to_normalized(K, ua[ok] + rng.normal(0, 0.5, (ok.sum(), 2)))
    xb = geo.to_normalized(K, ub[ok] + rng.normal(0, 0.5, (ok.sum(), 2)))
    chosen, _ = geo.choose_relative_pose(geo.relative_pose_candidates(xa, xb, 2e-3)[0])
    assert rot_err(cb.pose.R @ ca.pose.R.T, chosen["pose"].R) < 1.0
    t_true = cb.pose.t - cb.pose.R @ ca.pose.R.T @ ca.pose.t
    assert chosen["pose"].t @ (t_true / np.linalg.norm(t_true)) > np.cos(np.radians(2.0))


def test_focal_far_from_its_calibration_is_unreliable():
    """A camera whose calibration reported f = 1050 +- 1 % while its true focal is 1000: the
    BA moves it some prior sigmas; the variant is unreliable once that exceeds the threshold,
    and a camera without a reported sigma is never judged."""
    from dataclasses import replace as dc_replace

    from webcam3d.recon.main import focal_drift, run_variant

    problem, _ = facing_pair(2)
    problem.cams[0] = dc_replace(problem.cams[0], f_sigma_rel=0.01)
    # cam1's focal has no calibrated sigma and its marginal 1-sigma stays at the 20 % prior: that
    # check (pose_sigma_verdict) is off here, this test is about the drift from the calibration
    res, m = run_variant(problem, ReconOptions(setting="SO", sanity_max_focal_sigma_rel=1.0))
    z = m["sanity"]["focal_drift_sigmas"]
    assert set(z) == {"cam0"} and z == focal_drift(problem, res.state, ReconOptions(setting="SO"))
    _, m1 = run_variant(problem, ReconOptions(setting="SO", sanity_max_focal_sigmas=min(z["cam0"] / 2, 1.0),
                                              sanity_max_focal_sigma_rel=1.0))
    assert m1["status"] == "unreliable" and "cam0" in m1["reason"] and "sigma" in m1["reason"]
    assert m["status"] == ("ok" if z["cam0"] <= 4 else "unreliable")


def test_static_dynamic_variant_whose_objects_were_all_dropped_is_not_ok(monkeypatch):
    """The status logic: when every associated object is dropped, SD_* is static only
    (unreliable) and DO has no structure (failed)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from synthetic import scene

    from webcam3d.recon import sfm
    from webcam3d.recon.main import run_variant

    def drop_all(problem, state, opts):
        ids = sorted({int(o) for o in state.spline_object.values()})
        state.splines.clear()
        state.spline_object.clear()
        return ids

    monkeypatch.setattr(sfm, "reject_inconsistent_objects", drop_all)
    _, prob = scene(seed=0, duration=12.0, nobj=2)
    res, m = run_variant(prob, ReconOptions(setting="SD_un"))
    assert res.info["objects_dropped"] == [0, 1] and not res.state.splines
    assert m["status"] == "unreliable" and "no trajectory left" in m["reason"] and "static only" in m["reason"]
    res, m = run_variant(prob, ReconOptions(setting="DO"))
    assert m["status"] == "failed" and "no trajectory left" in m["reason"]
