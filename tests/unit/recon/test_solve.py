"""webcam3d.recon.solve: the numpy-assembled normal equations give GTSAM's damped step."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import gtsam
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))

from test_plane_prior import degenerate_scene  # noqa: E402

from webcam3d.camera import Pose  # noqa: E402
from webcam3d.recon import graph, lm  # noqa: E402
from webcam3d.recon.sfm import ReconOptions  # noqa: E402
from webcam3d.recon.solve import BAND, NormalEquations, _band_matvec  # noqa: E402
from webcam3d.recon.spline import Spline  # noqa: E402


def _perturbed_state(state, seed: int = 0):
    """The true state moved off its optimum (points, control points, second pose, focal, sync)."""
    rng = np.random.default_rng(seed)
    st = replace(state, poses=dict(state.poses), intr=dict(state.intr), sync=dict(state.sync),
                 points={p: X + rng.normal(0, 0.05, 3) for p, X in state.points.items()},
                 splines={s: Spline(sp.t0, sp.h, sp.ctrl + rng.normal(0, 0.05, sp.ctrl.shape))
                          for s, sp in state.splines.items()})
    P = st.poses[1]
    st.poses[1] = Pose(P.R @ gtsam.Rot3.Expmap(rng.normal(0, 2e-3, 3)).matrix(), P.t + rng.normal(0, 0.05, 3))
    st.intr[1] = st.intr[1] * np.array([1.03, 1, 1, 1]) + np.array([0, 0, 0, 0.01])
    a, b = st.sync[1]
    st.sync[1] = (a * (1 + 1e-4), b + 0.02)
    return st


def _gtsam_step(G, values, lam):
    lin = G.graph.linearize(values)
    last = [k for k in values.keys() if chr(gtsam.Symbol(k).chr()) in "xks"]
    order = gtsam.Ordering.ColamdConstrainedLastGaussianFactorGraph(lin, last) if last \
        else gtsam.Ordering.ColamdGaussianFactorGraph(lin)
    dims: dict[int, list[int]] = {}
    for k in values.keys():
        dims.setdefault(6 if chr(gtsam.Symbol(k).chr()) == "x" else len(np.atleast_1d(lm._value_vector(values, k))),
                        []).append(k)
    floor = 1e-9 * max(G.batch.diag_max, 1.0)
    delta = lm._damping(lin, dims, G.batch.diag, lam, floor).optimize(order)
    return lin, delta, floor


CASES = {"SD_un": {}, "SD_sc": {}, "SO": {}, "DO": {},
         "fixed cameras": {"use_static": False, "fix_cameras": True, "optimise_sync": False}}


@pytest.mark.parametrize("case", list(CASES))
def test_step_gradient_and_prediction_match_gtsam(case):
    _, problem, state, gauge = degenerate_scene()
    st = _perturbed_state(state)
    setting = "SD_un" if case == "fixed cameras" else case
    opts = replace(ReconOptions(setting=setting).ba(motion_sigma=1.0), **CASES[case])
    G = graph.build_graph(problem, st, opts, gauge)
    v = G.values
    err = lm.evaluate_at(G, v, True)
    ne = NormalEquations(G, v)
    assert ne.supported
    ne.assemble(v)
    for lam in (1e-4, 1.0):
        lin, d_ref, floor = _gtsam_step(G, v, lam)
        delta, pred = ne.solve(lam, G.batch.diag, floor)
        scale = max(np.abs(d_ref.at(k)).max() for k in v.keys())
        assert scale > 1e-6
        for k in v.keys():
            np.testing.assert_allclose(delta.at(k), d_ref.at(k), rtol=0, atol=1e-7 * scale)
        pred_ref = err - lin.error(d_ref)
        assert pred == pytest.approx(pred_ref, rel=1e-6)
    grad = lin.gradientAtZero()
    gmax = np.abs(ne.g).max()
    for k, o, d in ne.key_cols:
        np.testing.assert_allclose(ne.g[o:o + d], grad.at(k), rtol=0, atol=1e-9 * gmax)


def test_levenberg_marquardt_same_result_with_either_solver():
    _, problem, state, gauge = degenerate_scene()
    st = _perturbed_state(state, seed=2)
    opts = ReconOptions(setting="SD_un").ba(motion_sigma=1.0)
    out = {}
    for solver in ("gtsam", "sparse"):
        G = graph.build_graph(problem, st, opts, gauge)
        res, iters, _ = lm.levenberg_marquardt(G, G.values, 30, 1e-6, solver=solver)
        out[solver] = (lm.evaluate_at(G, res, False), iters, res)
    (e1, i1, r1), (e2, i2, r2) = out["gtsam"], out["sparse"]
    assert e2 == pytest.approx(e1, rel=1e-8) and i1 == i2
    e0 = lm.evaluate_at(graph.build_graph(problem, st, opts, gauge), graph.build_graph(problem, st, opts, gauge).values, False)
    assert e1 < 0.5 * e0
    for k in r1.keys():
        a, b = lm._value_vector(r1, k) if chr(gtsam.Symbol(k).chr()) != "x" else r1.atPose3(k).matrix(), \
            lm._value_vector(r2, k) if chr(gtsam.Symbol(k).chr()) != "x" else r2.atPose3(k).matrix()
        np.testing.assert_allclose(b, a, rtol=1e-7, atol=1e-7)


def test_band_matvec_matches_dense():
    rng = np.random.default_rng(0)
    n = 40
    A = rng.normal(size=(n, n))
    A = A + A.T
    A[np.abs(np.subtract.outer(np.arange(n), np.arange(n))) > BAND] = 0.0
    ab = np.zeros((BAND + 1, n))
    for k in range(BAND + 1):
        ab[BAND - k, k:] = np.diag(A, k)
    x = rng.normal(size=n)
    np.testing.assert_allclose(_band_matvec(ab, x), A @ x, rtol=1e-12, atol=1e-12)


def test_not_positive_definite_raises_runtime_error():
    """A negative damping makes the Point3 block indefinite: RuntimeError (LM then damps more)."""
    _, problem, state, gauge = degenerate_scene()
    opts = ReconOptions(setting="SD_un").ba(motion_sigma=1.0)
    G = graph.build_graph(problem, _perturbed_state(state), opts, gauge)
    lm.evaluate_at(G, G.values, True)
    ne = NormalEquations(G, G.values)
    ne.assemble(G.values)
    with pytest.raises(RuntimeError):
        ne.solve(-10.0, G.batch.diag, 1.0)
