"""Marginal 1-sigmas of the relative poses (webcam3d.recon.ba.relative_pose_sigmas), the
verdict built on them (main.pose_sigma_verdict), the family transfer of points beyond the
plane at infinity (family.transfer) and the early stop of the plane-prior search."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from synthetic import scene  # noqa: E402
from test_plane_prior import degenerate_scene, wrong_member  # noqa: E402

from webcam3d.recon import family  # noqa: E402
from webcam3d.recon.ba import optimise, relative_pose_sigmas  # noqa: E402
from webcam3d.recon.factors import project  # noqa: E402
from webcam3d.recon.main import pose_sigma_verdict  # noqa: E402
from webcam3d.recon.problem import Problem, State, StaticObs  # noqa: E402
from webcam3d.recon.sfm import ReconOptions, plane_prior  # noqa: E402


def _static_state(gt, problem):
    cams = gt["cameras"]
    return State(poses={i: c.pose for i, c in enumerate(cams)}, intr={i: np.array(c.intrinsics.params) for i, c in enumerate(cams)},
                 sync={i: (1.0, 0.0) for i in range(len(cams))}, points={i: gt["points"][i] for i in range(len(gt["points"]))},
                 static_inlier=np.ones(len(problem.static), bool), dynamic_inlier=np.zeros(len(problem.dynamic), bool))


def _so_ba(problem, state, sigma_px=1.0):
    opts = ReconOptions(setting="SO", sigma_px=sigma_px)
    d0 = float(np.linalg.norm(state.poses[0].centre - state.poses[1].centre))
    return optimise(problem, state, opts.ba(max_iterations=20), (0, 1, d0))[0]


def test_relative_pose_sigmas_shape_and_noise_scaling():
    gt, problem = scene(seed=0, ncam=3, npts=150)
    problem = Problem(problem.cams, problem.ref, problem.static)
    state = _so_ba(problem, _static_state(gt, problem))
    sig = relative_pose_sigmas(state, 0)
    assert set(sig) == {0, 1, 2} and set(sig[0]) == {"focal_rel"}
    for c in (1, 2):
        assert set(sig[c]) == {"rotation_deg", "translation_direction_deg", "focal_rel"}
        assert all(np.isfinite(v) and v > 0 for v in sig[c].values())
        # a well-posed 3-camera scene at 0.3 px: sub-degree poses, focal to a few per cent
        assert sig[c]["rotation_deg"] < 0.5 and sig[c]["translation_direction_deg"] < 1.0 and sig[c]["focal_rel"] < 0.03
    # half the assumed observation noise: (nearly) half the pose sigmas (the weak priors barely count)
    half = relative_pose_sigmas(_so_ba(problem, _static_state(gt, problem), sigma_px=0.5), 0)
    for c in (1, 2):
        assert half[c]["translation_direction_deg"] / sig[c]["translation_direction_deg"] == pytest.approx(0.5, abs=0.08)


def test_relative_pose_sigmas_of_a_degenerate_pair_show_the_focal_family():
    _, problem, state, gauge = degenerate_scene()
    so = Problem(problem.cams, problem.ref, problem.static)
    st = optimise(so, state, ReconOptions(setting="SO").ba(max_iterations=10), gauge)[0]
    sig = relative_pose_sigmas(st, 0)
    assert sig[1]["focal_rel"] > 0.1 and sig[0]["focal_rel"] > 0.1  # only the 20 % prior holds the focal
    assert "focal" in pose_sigma_verdict({"cam0": sig[0], "cam1": sig[1]}, ReconOptions())


def test_relative_pose_sigmas_unavailable_without_a_graph():
    gt, problem = scene(seed=0, ncam=2)
    assert relative_pose_sigmas(_static_state(gt, problem), 0) == {}


def test_pose_sigma_verdict_thresholds_and_wording():
    o = ReconOptions()
    good = {"cam0": {"focal_rel": 0.03}, "cam1": {"rotation_deg": 0.4, "translation_direction_deg": 1.2, "focal_rel": 0.04}}
    assert pose_sigma_verdict(good, o) == "" and pose_sigma_verdict({}, o) == "" and pose_sigma_verdict(None, o) == ""
    far = {"cam0": {"focal_rel": 0.14}, "cam1": {"rotation_deg": 1.6, "translation_direction_deg": 16.3, "focal_rel": 0.14}}
    why = pose_sigma_verdict(far, o)
    assert why.startswith("pose not determined") and "cam1 16.3 deg" in why and "cam0 14.0%" in why
    assert pose_sigma_verdict(far, replace(o, sanity_max_tdir_sigma_deg=20, sanity_max_focal_sigma_rel=0.2)) == ""
    assert pose_sigma_verdict({"indeterminant": "x"}, o) == ""  # unknown: no verdict


def test_transfer_mirrors_points_carried_through_the_plane_at_infinity():
    """Far points (a skyline) that the projective move along the focal family carries
    through the plane at infinity come back in front of the cameras, on the same ray (pixel)
    of the anchor camera; the near structure is untouched."""
    _, problem, state, gauge = degenerate_scene(noise_px=0.0)
    rng = np.random.default_rng(3)
    C0 = state.poses[0].centre
    far = {1000 + i: C0 + 2e5 * d / np.linalg.norm(d) for i, d in enumerate(rng.normal([0, 1, 0.05], [0.3, 0.1, 0.05], (40, 3)))}
    state = replace(state, points=dict(state.points) | far)
    X = np.array(list(far.values()))
    mirrored = []
    orig = family.member_points

    def counting(*a):
        out = orig(*a)
        mirrored.append(int(out[1].sum()))
        return out

    family.member_points = counting
    for s in (0.7, 0.8, 1.25, 1.4):
        try:
            new, _ = family.transfer(state, 0, s * state.intr[0][0], gauge[1], gauge[2])
        finally:
            family.member_points = orig if s == 1.4 else counting
        Xn = np.array([new.points[i] for i in far])
        for c in (0, 1):
            depth = Xn @ new.poses[c].R[2] + new.poses[c].t[2]
            assert (depth > 0).all(), (s, c)
        uv = project(state.poses[0].R, state.poses[0].t, state.intr[0], X)
        uvn = project(new.poses[0].R, new.poses[0].t, new.intr[0], Xn)
        assert np.abs(uv - uvn).max() < 1e-6
        near = np.array([state.points[i] for i in range(200)])
        uvs = project(state.poses[1].R, state.poses[1].t, state.intr[1], near)
        uvs_n = project(new.poses[1].R, new.poses[1].t, new.intr[1], np.array([new.points[i] for i in range(200)]))
        assert np.abs(uvs - uvs_n).max() < 1e-6
    family.member_points = orig
    assert sum(mirrored) > 0  # the scene does carry points through infinity (else the test says nothing)


def test_plane_prior_search_stops_when_the_minimiser_is_predicted_beyond_range():
    cams, problem, state, gauge = degenerate_scene()
    problem_w, wrong, _ = wrong_member(problem, state, gauge)  # root about -18 %
    # the search may go 10 %; the first three probes predict the minimiser beyond 15 %: stop there
    opts = ReconOptions(setting="SD_un", plane_prior_max_change=0.1, plane_prior_stop_change=0.15)
    new, rec = plane_prior(problem_w, wrong, opts, gauge)
    assert not rec["applied"] and rec["met"] is False and rec["stopped_early"] is True, rec
    assert len(rec["probes"]) == 3 and "predicted -1" in rec["reason"] and new is wrong
    # within range, the search goes on as before (and finds the focal: test_plane_prior)
    _, rec = plane_prior(problem_w, wrong, replace(opts, plane_prior_max_change=0.4, plane_prior_stop_change=0.6), gauge)
    assert rec["applied"] and len(rec["probes"]) > 3
