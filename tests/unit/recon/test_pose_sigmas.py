"""Marginal 1-sigmas of the relative poses (webcam3d.recon.marginals.relative_pose_sigmas), the
verdict built on them (main.pose_sigma_verdict), the observability probe's consistency rule
(focal_search.probe_cost_rise) and the early stop of the plane-prior search."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from synthetic import scene  # noqa: E402
from test_plane_prior import degenerate_scene, wrong_member  # noqa: E402

from webcam3d.recon.ba import optimise  # noqa: E402
from webcam3d.recon.focal_search import plane_prior, probe_cost_rise  # noqa: E402
from webcam3d.recon.main import pose_sigma_verdict  # noqa: E402
from webcam3d.recon.marginals import relative_pose_sigmas  # noqa: E402
from webcam3d.recon.options import ReconOptions  # noqa: E402
from webcam3d.recon.problem import Problem, State, StaticObs  # noqa: E402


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


def test_probe_cost_rise_drops_a_probe_off_the_valley_when_the_centre_is_a_minimum():
    """A -10 % probe BA that converged into another basin (12265 against 25.6; below the 1000x
    divergence rule) reads as a steep valley. The
    centre is the free-focal BA minimum, so a parabola through the probes whose minimum lies
    far below it is impossible: that probe is off the valley, the rise comes from the other side."""
    x = np.log(np.array([0.9, 1.0, 1.1]))
    E = np.array([12265.5, 25.6, 25.99])
    rise_old, _ = probe_cost_rise(x, E, np.radians(1.0))
    assert rise_old > 100  # without centre_is_minimum: observable
    rise, n = probe_cost_rise(x, E, np.radians(1.0), centre_is_minimum=True)
    assert n == 1 and rise == pytest.approx((25.99 - 25.6) / 25.6 * (0.1 / np.log(1.1)) ** 2, rel=1e-6)
    # a consistent valley (parabola minimum 0.5 % below the centre) is kept
    Et = np.array([104.92, 93.49, 96.37])
    assert probe_cost_rise(x, Et, np.radians(1.0), centre_is_minimum=True) == probe_cost_rise(x, Et, np.radians(1.0))
    # a probe in a local minimum (539.7 against 280.4): dropped, flat valley
    rise_b, n_b = probe_cost_rise(x, np.array([539.66, 280.39, 281.42]), np.radians(1.0), centre_is_minimum=True)
    assert n_b == 1 and 0 < rise_b < 0.01
