"""The static-consistency check of static + dynamic reconstructions
(webcam3d.recon.sfm.static_consistency) and its verdict (main.static_consistency_verdict):
trajectory observations with a systematic error pull the cameras away from where the static
matches put them, and the check measures by how much."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from synthetic import scene, trajectory  # noqa: E402

from webcam3d.recon.ba import optimise  # noqa: E402
from webcam3d.recon.main import static_consistency_verdict  # noqa: E402
from webcam3d.recon.problem import DynamicObs, Problem, State  # noqa: E402
from webcam3d.recon.sfm import ReconOptions, static_consistency  # noqa: E402
from webcam3d.recon.spline import fit_spline  # noqa: E402


def _joint(bias_px: float):
    """A 2-camera scene at its true cameras, joint (SD_un) BA after adding bias_px to the v of
    camera 1's trajectory observations. Returns (problem, state, gauge, opts)."""
    gt, problem = scene(seed=3, ncam=2, npts=120, nobj=2, duration=30.0)
    dyn = problem.dynamic
    uv = dyn.uv.copy()
    uv[dyn.cam == 1, 1] += bias_px
    problem = Problem(problem.cams, problem.ref, problem.static, DynamicObs(dyn.object_id, dyn.cam, dyn.frame, uv))
    cams = gt["cameras"]
    t = np.arange(-1.0, 31.0, 0.1)
    splines = {o: fit_spline(t, trajectory(o, t), 0.5) for o in range(2)}
    state = State(poses={i: c.pose for i, c in enumerate(cams)}, intr={i: np.array(c.intrinsics.params) for i, c in enumerate(cams)},
                  sync={i: (c.alpha, c.beta) for i, c in enumerate(problem.cams)},
                  points={i: gt["points"][i] for i in range(len(gt["points"]))}, splines=splines,
                  spline_object={0: 0, 1: 1}, static_inlier=np.ones(len(problem.static), bool),
                  dynamic_inlier=np.ones(len(problem.dynamic), bool))
    opts = ReconOptions(setting="SD_un", sanity_max_static_chi2=50.0)
    gauge = (0, 1, float(np.linalg.norm(cams[0].pose.centre - cams[1].pose.centre)))
    state, _ = optimise(problem, state, replace(opts.ba(motion_sigma=1.0), max_iterations=20), gauge)
    return problem, state, gauge, opts


def test_consistent_trajectories_pass_and_a_biased_camera_fails():
    problem, state, gauge, opts = _joint(0.0)
    rec = static_consistency(problem, state, opts, gauge)
    assert set(rec) >= {"chi2", "sigma_static_px", "static_only_moves", "static_rows"}
    assert rec["static_rows"] > 100 and 0.2 < rec["sigma_static_px"] < 0.45  # the scene's 0.3 px noise
    assert rec["chi2"] < opts.sanity_max_static_chi2
    assert static_consistency_verdict(rec, opts) == ""
    problem, state, gauge, opts = _joint(1.5)
    bad = static_consistency(problem, state, opts, gauge)
    assert bad["chi2"] > 10 * max(rec["chi2"], 1.0) and bad["chi2"] > opts.sanity_max_static_chi2
    assert bad["static_only_moves"]["cam1"]["rotation_change_deg"] > rec["static_only_moves"]["cam1"]["rotation_change_deg"]
    why = static_consistency_verdict(bad, opts)
    assert why.startswith("static and dynamic correspondences disagree") and "cam1" in why


def test_static_consistency_only_for_static_plus_dynamic_settings():
    problem, state, gauge, opts = _joint(0.0)
    assert static_consistency(problem, state, replace(opts, setting="SO"), gauge) == {}
    assert static_consistency(problem, state, replace(opts, setting="DO"), gauge) == {}
    assert static_consistency(problem, replace(state, splines={}, spline_object={}), opts, gauge) == {}


def test_static_consistency_verdict_thresholds():
    assert static_consistency_verdict({"chi2": 1e6, "sigma_static_px": 0.1, "static_only_moves": {}}, ReconOptions()) == ""  # off
    o = ReconOptions(sanity_max_static_chi2=50.0)
    rec = {"chi2": 49.0, "sigma_static_px": 0.12, "static_only_moves": {
        "cam0": {"focal_change_rel": -0.2},
        "cam1": {"rotation_change_deg": 2.5, "translation_direction_change_deg": 35.0, "focal_change_rel": -0.25}}}
    assert static_consistency_verdict(rec, o) == ""
    assert static_consistency_verdict(None, o) == "" and static_consistency_verdict({}, o) == ""
    assert static_consistency_verdict({"reason": "static BA failed"}, o) == ""
    why = static_consistency_verdict(rec | {"chi2": 3460.0}, o)
    assert "chi-square 3460" in why and "cam1 2.5 deg rotation, 35.0 deg translation direction, -25% focal" in why
    assert static_consistency_verdict(rec | {"chi2": 3460.0}, replace(o, sanity_max_static_chi2=5000)) == ""
