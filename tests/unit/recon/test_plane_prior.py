"""Ground-plane prior (webcam3d.recon.planes, family, focal_search.plane_prior): on a pair whose
principal axes intersect, a family of reconstructions fits equally well; the trajectory
plane perpendicular to the facade picks the true focal."""

from __future__ import annotations

import numpy as np
import pytest

from webcam3d.camera import Camera, Intrinsics, Pose
from webcam3d.recon import family, planes
from webcam3d.recon.ba import optimise
from webcam3d.recon.focal_search import plane_prior
from webcam3d.recon.main import plane_prior_verdict
from webcam3d.recon.options import ReconOptions
from webcam3d.recon.problem import CameraInit, DynamicObs, Problem, State, StaticObs
from webcam3d.recon.spline import fit_spline

FPS = 10.0


def _path(o: int, t: np.ndarray) -> np.ndarray:
    """Objects on the ground plane z = 1 (centres), constant lane speed, gentle lateral wiggle."""
    return np.column_stack([-18 + 1.3 * t + 4 * o, -12 + 5 * o + 1.5 * np.sin(0.25 * t + o), np.ones_like(t)])


def degenerate_scene(seed: int = 0, noise_px: float = 0.2, wall: bool = True):
    """Two cameras looking at one point (principal axes coplanar: focal unobservable), static
    points on a facade y = 25 (or, wall=False, scattered in a box), objects on z = 1."""
    rng = np.random.default_rng(seed)
    cams = [Camera("cam0", Intrinsics(1280, 720, 1000, 640, 360, 0.0), Pose.look_at((-30, -40, 12), (0, 5, 3))),
            Camera("cam1", Intrinsics(1280, 720, 1100, 640, 360, 0.0), Pose.look_at((32, -36, 9), (0, 5, 3)))]
    n = 200
    if wall:
        P = np.column_stack([rng.uniform(-25, 25, n), np.full(n, 25.0), rng.uniform(0, 15, n)])
    else:
        P = np.column_stack([rng.uniform(-25, 25, n), rng.uniform(-5, 25, n), rng.uniform(0, 15, n)])
    t = np.arange(0, 30, 1 / FPS)
    pid, pc, puv, oo, oc, of, ouv = [], [], [], [], [], [], []
    for i, cam in enumerate(cams):
        uv, _ = cam.project(P)
        ok = cam.in_image(uv, 5)
        pid.append(np.flatnonzero(ok))
        pc.append(np.full(ok.sum(), i))
        puv.append(uv[ok] + rng.normal(0, noise_px, (ok.sum(), 2)))
        for o in range(4):
            uv, _ = cam.project(_path(o, t))
            ok = cam.in_image(uv, 5)
            oo.append(np.full(ok.sum(), o))
            oc.append(np.full(ok.sum(), i))
            of.append(np.flatnonzero(ok).astype(float))
            ouv.append(uv[ok] + rng.normal(0, noise_px, (ok.sum(), 2)))
    inits = [CameraInit(c.name, c.intrinsics, FPS, 1 / FPS, 0.0) for c in cams]
    problem = Problem(inits, 0, StaticObs(np.concatenate(pid), np.concatenate(pc), np.concatenate(puv)),
                      DynamicObs(np.concatenate(oo), np.concatenate(oc), np.concatenate(of), np.concatenate(ouv)))
    splines = {o: fit_spline(t, _path(o, t), 0.5, smooth=1e-3, t0=t[0] - 1e-6, t_end=t[-1] + 1e-6) for o in range(4)}
    state = State(poses={0: cams[0].pose, 1: cams[1].pose}, intr={i: np.array(c.intrinsics.params) for i, c in enumerate(cams)},
                  sync={0: (1 / FPS, 0.0), 1: (1 / FPS, 0.0)}, points={i: P[i] for i in range(n)}, splines=splines,
                  spline_object={o: o for o in range(4)}, static_inlier=np.ones(len(problem.static), bool),
                  dynamic_inlier=np.ones(len(problem.dynamic), bool))
    d0 = float(np.linalg.norm(cams[0].pose.centre - cams[1].pose.centre))
    return cams, problem, state, (0, 1, d0)


def wrong_member(problem, state, gauge, s=1.2):
    """The member of the family with camera 0's focal s times the truth, polished by a BA
    with that focal held, and a problem whose calibration guesses those focals."""
    opts = ReconOptions(setting="SD_un")
    f = s * state.intr[0][0]
    st, _ = family.transfer(state, 0, f, gauge[1], gauge[2])
    st, info = optimise(problem, st, opts.ba(motion_sigma=0.02 * 50, hold_focal=((0, f, 1e-5),)), gauge)
    guess = [CameraInit(c.name, Intrinsics(c.intrinsics.width, c.intrinsics.height, float(st.intr[i][0]), c.intrinsics.cx,
                                           c.intrinsics.cy, 0.0), c.fps, c.alpha, c.beta) for i, c in enumerate(problem.cams)]
    return Problem(guess, problem.ref, problem.static, problem.dynamic), st, info


def test_fit_plane_and_errors():
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(-5, 5, 50), rng.uniform(-5, 5, 50), np.zeros(50)])
    c, n = planes.fit_plane(X)
    assert abs(abs(n[2]) - 1) < 1e-12 and abs(c[2]) < 1e-12
    with pytest.raises(ValueError):
        planes.fit_plane(X[:2])
    assert planes.angle_deg(np.array([0, 0, 1.0]), np.array([0, 1.0, 0])) == pytest.approx(90.0)


def test_combine_flat_valley_takes_the_prior_root_and_curved_cost_dominates():
    d = np.array([-0.05, 0.0, 0.05])
    devs = (0.01 + 0.5 * d)[:, None]  # root at -0.02
    flat = 100 + 30 * d  # a slope but no curvature: model error, ignored
    x, sig, fit = planes.combine(d, flat, devs, np.radians(1.0), flat_curvature=200.0)
    assert x == pytest.approx(-0.02, abs=1e-9) and fit["cost_role"].startswith("flat")
    curved = 100 + 1e6 * (d - 0.01) ** 2  # a well-posed pair: minimum at +0.01
    x, sig, fit = planes.combine(d, curved, devs, np.radians(1.0), flat_curvature=200.0)
    assert x == pytest.approx(0.01, abs=2e-3) and fit["cost_role"] == "combined"


def test_transfer_keeps_projections_on_a_degenerate_pair():
    cams, problem, state, gauge = degenerate_scene(noise_px=0.0)
    new, rms = family.transfer(state, 0, 1.2 * state.intr[0][0], 1, gauge[2])
    assert rms < 1e-6  # axes intersect: exactly degenerate
    X = np.array([state.points[i] for i in sorted(state.points)])
    Xn = np.array([new.points[i] for i in sorted(state.points)])
    from webcam3d.recon.factors import project

    for c in (0, 1):
        uv = project(state.poses[c].R, state.poses[c].t, state.intr[c], X)
        uvn = project(new.poses[c].R, new.poses[c].t, new.intr[c], Xn)
        assert np.abs(uv - uvn).max() < 1e-6
    assert np.linalg.norm(new.poses[0].centre - new.poses[1].centre) == pytest.approx(gauge[2])
    assert abs(new.intr[1][0] / state.intr[1][0] - 1) > 0.05  # the other focal moved with it


def test_plane_prior_recovers_the_focal_of_a_degenerate_pair():
    cams, problem, state, gauge = degenerate_scene()
    problem_w, wrong, info = wrong_member(problem, state, gauge)
    # the wrong member fits the observations as well as the truth: reprojection cannot tell
    _, info_true = optimise(problem, state, ReconOptions(setting="SD_un").ba(motion_sigma=1.0), gauge)
    assert info["error_after"] < 1.05 * info_true["error_after"] + 1.0
    assert abs(wrong.intr[0][0] / 1000 - 1) > 0.15
    new, rec = plane_prior(problem_w, wrong, ReconOptions(setting="SD_un"), gauge)
    assert rec["applied"] and rec["static_planes"][0]["relation"] == "perpendicular"
    assert abs(new.intr[0][0] / 1000 - 1) < 0.02, rec
    assert abs(new.intr[1][0] / 1100 - 1) < 0.02, rec
    assert rec["deviation_after_deg"] < 0.3
    assert plane_prior_verdict(rec, ReconOptions()) == ""


def test_without_a_relation_the_unobservable_focal_is_reported():
    cams, problem, state, gauge = degenerate_scene(wall=False)
    problem_w, wrong, _ = wrong_member(problem, state, gauge)
    new, rec = plane_prior(problem_w, wrong, ReconOptions(setting="SD_un"), gauge)
    assert not rec["applied"] and new is wrong
    assert rec["focal_observable"] is False
    assert "focal not observable" in plane_prior_verdict(rec, ReconOptions())


def test_static_only_variant_of_a_facing_pair_reports_the_unobservable_focal():
    """Cameras facing each other (principal axes nearly coplanar): the SO variant is
    unreliable with the reason, not ok with a focal nobody determined."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from test_sanity import facing_pair

    from webcam3d.recon.main import run_variant

    problem, _ = facing_pair(2)
    m = run_variant(problem, ReconOptions(setting="SO"))[1]
    assert m["status"] == "unreliable" and "focal not observable" in m["reason"], m["reason"]
    assert m["reconstruction"]["plane_prior"]["focal_observable"] is False


def test_probe_cost_rise_drops_a_diverged_probe():
    from webcam3d.recon.focal_search import probe_cost_rise
    x = np.log(np.array([0.9, 1.0, 1.1]))
    # a flat valley (0.4 % over +10 %) with the -10 % probe diverged
    E = np.array([4.27e14, 280.39, 281.42])
    rise, n = probe_cost_rise(x, E, np.radians(1.0))
    assert n == 1 and 0 < rise < 0.01
    # a parabola with its minimum at 0: the one-sided rise equals the three-probe one
    c = 50.0
    Ep = 100.0 + 0.5 * c * x**2
    full, n0 = probe_cost_rise(x, Ep, np.radians(1.0))
    one, _ = probe_cost_rise(x, np.array([1e9, Ep[1], Ep[2]]), np.radians(1.0))
    assert n0 == 0 and full == pytest.approx(0.5 * c * 0.01 / 100.0, rel=0.05)
    assert one == pytest.approx(full, rel=0.1)
    # both sides diverged: unknown
    assert np.isnan(probe_cost_rise(x, np.array([1e9, 100.0, 1e9]), np.radians(1.0))[0])


def test_nearly_collinear_trajectories_define_no_plane():
    """Objects on one straight street (spread across the line 0.09 of its length): the
    trajectory plane may turn about the line, so no relation is formed; four lanes are a plane."""
    _, _, state, _ = degenerate_scene()
    rel, why = planes.find_relation(state, 60.0)
    assert rel is not None and why == ""
    t = np.arange(0, 30, 1 / FPS)

    def lane(o):  # 40 m along x, 0.5 m of wiggle across it
        return np.column_stack([-18 + 1.3 * t + 2 * o, 10 + 0.5 * np.sin(0.25 * t + o), np.ones_like(t)])

    line = {o: fit_spline(t, lane(o), 0.5, smooth=1e-3, t0=t[0] - 1e-6, t_end=t[-1] + 1e-6) for o in range(4)}
    rel, why = planes.find_relation(State(poses=state.poses, intr=state.intr, points=state.points, splines=line,
                                          spline_object={o: o for o in range(4)}), 60.0)
    assert rel is None and "nearly collinear" in why
    assert planes.find_relation(State(poses=state.poses, intr=state.intr, points=state.points, splines=line,
                                      spline_object={o: o for o in range(4)}), 60.0, min_aspect=0.0)[0] is not None
