"""Ground-truth evaluation of a reconstruction (webcam3d.evaluation.reconstruction): trajectory samples are
compared with the true object their observations show."""

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "recon"))
from synthetic import scene, trajectory  # noqa: E402

from webcam3d.evaluation.reconstruction import gt_errors, observation_identities, sample_identities  # noqa: E402
from webcam3d.recon.problem import DynamicObs, Problem, State  # noqa: E402

SWITCH_T = 7.0  # world time at which the composite trajectory goes from object 0 to object 1


@pytest.fixture(scope="module")
def composite():
    """A trajectory whose observations show object 0 before SWITCH_T and object 1 after it in
    every camera (both cameras' tracks changed identity where the objects met), reconstructed
    exactly: the true cameras, sync and positions."""
    gt, prob = scene(seed=0, duration=20.0)
    fps, t0 = gt["fps"], gt["t0"]
    dyn = prob.dynamic
    tw = np.array([t0[c] for c in dyn.cam]) + dyn.frame / np.array([fps[c] for c in dyn.cam])
    keep = np.where(dyn.object_id == 0, tw < SWITCH_T, tw >= SWITCH_T)
    comp = DynamicObs(np.zeros(keep.sum(), np.int64), dyn.cam[keep], dyn.frame[keep], dyn.uv[keep])
    problem = Problem(prob.cams, prob.ref, prob.static, comp)
    state = State(poses={i: c.pose for i, c in enumerate(gt["cameras"])},
                  intr={i: np.array([c.intrinsics.f, c.intrinsics.cx, c.intrinsics.cy, c.intrinsics.k])
                        for i, c in enumerate(gt["cameras"])},
                  sync={i: (1.0 / fps[i], t0[i] - t0[gt["ref"]]) for i in range(len(fps))})
    t_ref = np.unique(state.times(comp))
    t_world = t_ref + t0[gt["ref"]]
    X = np.where((t_world < SWITCH_T)[:, None], trajectory(0, t_world), trajectory(1, t_world))
    traj = pd.DataFrame({"object_id": 0, "t": t_ref, "x": X[:, 0], "y": X[:, 1], "z": X[:, 2]})
    t = np.arange(-2, 24, 0.05)
    objects = pd.concat([pd.DataFrame({"object_id": o, "t": t, **dict(zip("xyz", trajectory(o, t).T))}) for o in range(2)])
    rows = []
    for i, cam in enumerate(gt["cameras"]):
        j = np.arange(int(20.0 * fps[i]))
        for o in range(2):
            uv, _ = cam.project(trajectory(o, t0[i] + j / fps[i]))
            rows.append(pd.DataFrame({"camera": cam.name, "frame": j, "object_id": o, "x0": uv[:, 0] - 8, "x1": uv[:, 0] + 8,
                                      "y0": uv[:, 1] - 12, "y1": uv[:, 1] + 12, "visible_fraction": 1.0}))
    vis = pd.concat(rows, ignore_index=True)
    gt_cams = {c.name: (c, fps[i], t0[i]) for i, c in enumerate(gt["cameras"])}
    return problem, state, gt_cams, objects, traj, vis, tw[keep]


def test_observation_identities_nearest_within_radius(composite):
    problem, _, _, _, _, vis, tw = composite
    ids = observation_identities(problem, vis)
    assert np.array_equal(ids, np.where(tw < SWITCH_T, 0, 1))
    # an observation far from every object, or in a frame without ground truth, shows none
    dyn = problem.dynamic
    moved = DynamicObs(dyn.object_id, dyn.cam, dyn.frame, dyn.uv + [0.0, 500.0])
    assert (observation_identities(Problem(problem.cams, problem.ref, problem.static, moved), vis) == -1).all()
    assert (observation_identities(problem, vis[vis.frame > 10**6]) == -1).all()


def test_sample_identities_nearest_observation_in_window():
    t_obs = np.array([0.0, 0.1, 0.2, 0.3, 1.0, 1.1, 1.2, 5.0])
    ids = np.array([3, 3, 4, 3, 4, 4, -1, -1])
    out = sample_identities(np.array([0.1, 0.19, 1.25, 3.0, 5.0]), t_obs, ids, window_s=0.3)
    assert out.tolist() == [3, 4, 4, -1, -1]
    assert sample_identities(np.array([0.0]), t_obs[:1], ids[:1]).tolist() == [3]
    assert (sample_identities(np.array([0.0]), t_obs, np.full(len(t_obs), -1)) == -1).all()


def test_composite_trajectory_is_compared_with_the_object_it_shows(composite):
    problem, state, gt_cams, objects, traj, vis, _ = composite
    one = gt_errors(problem, state, gt_cams, objects, None, traj)
    seen = gt_errors(problem, state, gt_cams, objects, None, traj, visibility=vis)
    # without the 2D ground truth the part that follows object 1 is compared with object 0
    assert one["trajectory_3d_error"]["mean"] > 1.0
    assert seen["trajectory_3d_error"]["mean"] < 1e-3  # the true paths are sampled every 0.05 s
    # the object the whole trajectory is closest to is object 1 (13 of its 20 s): the samples
    # before the switch are the ones its observations give another identity
    n_before = int((traj.t + gt_cams["cam0"][2] < SWITCH_T).sum())
    assert seen["trajectory_3d_error"]["relabelled"] == n_before
    assert seen["trajectory_3d_error"]["n"] == len(traj)
