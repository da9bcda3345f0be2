"""Tests of webcam3d.sync.pair (sync_pair) on synthetic 3D trajectories projected through camera.py."""

from __future__ import annotations

import numpy as np
import pytest

from webcam3d.camera import fundamental_from_cameras
from webcam3d.sync import SyncConf, invert_pair, sync_pair

from .common import CONF, _check_accuracy
from .synthetic_sync import scene, two_cameras


@pytest.fixture(scope="module")
def result_static(data):
    ta, tb, fa, fb, _ = data
    ca, cb = two_cameras()
    return sync_pair(ta, tb, fa, fb, CONF, F=fundamental_from_cameras(ca, cb), names=("cam0", "cam1"))


@pytest.fixture(scope="module")
def result_free(data_few):
    ta, tb, fa, fb, _ = data_few
    return sync_pair(ta, tb, fa, fb, CONF, names=("cam0", "cam1"))


def test_smoke_and_record(result_static, data):
    r = result_static
    for key in ("a", "b", "alpha_a", "beta_a", "alpha_b", "beta_b", "sigma_b", "track_pairs", "score_curve", "F"):
        assert key in r
    assert len(r["score_curve"]["offset_s"]) == len(r["score_curve"]["score"]) > 100
    assert r["F_source"] == "static"


def test_accuracy_static_F(result_static, data):
    _check_accuracy(result_static, data[4])


def test_accuracy_trajectory_only(result_free, data_few):
    """No static F: the model (F or H) is estimated from the trajectories themselves."""
    _check_accuracy(result_free, data_few[4])
    assert result_free["F_source"] == "trajectories"


@pytest.mark.parametrize("which", ["static", "free"])
def test_association(which, result_static, result_free, data, data_few):
    r = result_static if which == "static" else result_free
    truth = set((data if which == "static" else data_few)[4]["common"])
    got = {(p["track_a"], p["track_b"]) for p in r["track_pairs"]}
    assert len(got) >= 0.75 * len(truth)
    assert len(got & truth) / len(got) >= 0.9  # unmatched extra tracks are not associated


def test_exact_without_noise():
    """Without pixel noise the method is exact to a few hundredths of a frame."""
    ta, tb, fa, fb, truth = scene(seed=0, noise_px=0.0)
    ca, cb = two_cameras()
    r = sync_pair(ta, tb, fa, fb, CONF, F=fundamental_from_cameras(ca, cb))
    _check_accuracy(r, truth, tol_frames=0.02)


def test_convention_design(result_static):
    """t = alpha * frame + beta gives the same instant for corresponding frames."""
    r = result_static
    fa = 300.0
    fb = r["a"] * fa + r["b"]
    assert r["alpha_a"] * fa + r["beta_a"] == pytest.approx(r["alpha_b"] * fb + r["beta_b"], abs=1e-9)
    assert r["alpha_a"] == pytest.approx(1 / r["fps_a"])


def test_swap_inverts(data, result_static):
    ta, tb, fa, fb, _ = data
    ca, cb = two_cameras()
    r2 = sync_pair(tb, ta, fb, fa, CONF, F=fundamental_from_cameras(cb, ca))
    a_inv, b_inv = invert_pair(result_static)
    assert r2["status"] == "ok"
    assert r2["a"] == pytest.approx(a_inv, rel=5e-4)
    # compare the mapping at the middle of the sequence, frames of camera a
    fb_mid = 900.0
    assert abs((r2["a"] * fb_mid + r2["b"]) - (a_inv * fb_mid + b_inv)) < 0.3


def test_large_offset():
    """An offset beyond 2 minutes is found with the same accuracy (search range ±130 s)."""
    ta, tb, fa, fb, truth = scene(seed=3, offset_s=-121.3, duration=180.0)
    ca, cb = two_cameras()
    r = sync_pair(ta, tb, fa, fb, CONF, F=fundamental_from_cameras(ca, cb))
    _check_accuracy(r, truth)


def test_no_overlap_fails():
    ta, _, fa, fb, _ = scene(seed=1, offset_s=0.0, duration=40.0)
    _, tb, _, _, _ = scene(seed=1, offset_s=0.0, duration=40.0)
    tb = tb.assign(frame=tb.frame + int(400 * fb))  # b's motion happens 400 s later: beyond the range
    r = sync_pair(ta, tb, fa, fb, CONF)
    assert r["status"] == "failed"
    assert "overlap" in r["reason"]


def test_single_short_track_fails(data_few):
    ta, tb, fa, fb, _ = data_few
    tid = ta.track_id.iloc[0]
    short = ta[ta.track_id == tid].head(int(1.5 * fa))  # 1.5 s of one object
    r = sync_pair(short, tb, fa, fb, CONF)
    assert r["status"] == "failed"
    assert r["reason"]


def test_empty_tracks_fail(data):
    ta, tb, fa, fb, _ = data
    r = sync_pair(ta.iloc[:0], tb, fa, fb, CONF)
    assert r["status"] == "failed" and "no usable track" in r["reason"]


def test_deterministic(data_few, result_free):
    ta, tb, fa, fb, _ = data_few
    r2 = sync_pair(ta, tb, fa, fb, CONF, names=("cam0", "cam1"))
    assert r2["b"] == result_free["b"] and r2["a"] == result_free["a"]


def test_wrong_static_F_falls_back_to_trajectories(data_few):
    """A static F that does not explain the tracks is not trusted: trajectory models take over."""
    ta, tb, fa, fb, truth = data_few
    rng = np.random.default_rng(1)
    F_bad = rng.normal(size=(3, 3))
    r = sync_pair(ta, tb, fa, fb, SyncConf(search_range_s=130.0, check_static=True), F=F_bad)
    assert r["static_F_given"] and r["F_source"] == "trajectories"
    _check_accuracy(r, truth)


@pytest.mark.slow
def test_trajectory_only_many_objects():
    """12 objects at once plus 4 unmatched per camera, no static F: track-pair H hypotheses."""
    ta, tb, fa, fb, truth = scene(seed=4, n_common=12, n_extra=4, duration=120.0)
    r = sync_pair(ta, tb, fa, fb, CONF)
    _check_accuracy(r, truth)
    got = {(p["track_a"], p["track_b"]) for p in r["track_pairs"]}
    assert len(got) >= 8 and len(got & set(truth["common"])) / len(got) >= 0.9


def test_trajectory_only_models_need_their_own_clearer_peak(result_free, data_few, result_static, data):
    """min_peak_ratio_trajectory gates F/H fitted to the trajectories alone (a free model also
    fits chance pairings); a static F is judged by min_peak_ratio only."""
    from dataclasses import replace

    ratio = result_free["peak_ratio"]
    assert result_free["status"] == "ok" and ratio >= CONF.min_peak_ratio_trajectory
    ta, tb, fa, fb, _ = data_few
    strict = replace(CONF, min_peak_ratio_trajectory=ratio * 1.05)
    r = sync_pair(ta, tb, fa, fb, strict, names=("cam0", "cam1"))
    assert r["status"] == "failed" and "trajectories alone" in r["reason"]
    ta, tb, fa, fb, _ = data
    ca, cb = two_cameras()
    r = sync_pair(ta, tb, fa, fb, replace(CONF, min_peak_ratio_trajectory=1e6), F=fundamental_from_cameras(ca, cb),
                  names=("cam0", "cam1"))
    assert r["status"] == "ok" and r["F_source"] == "static"
    assert r["b"] == pytest.approx(result_static["b"])


def test_model_order_most_constrained_first():
    """H (point to point) is searched before F (point to line); unknown kinds last, order kept."""
    from webcam3d.sync import model_order

    assert model_order(SyncConf(models=("F", "H"))) == ["H", "F"]
    assert model_order(SyncConf(models=("F",))) == ["F"]
    assert model_order(SyncConf(models=())) == []


def test_sync_pair_reports_pairs_within_the_median_bound(result_static):
    """The reported pairs of a static-F (Sampson) record all pass the 1-D median bound; the
    refinement's pair count is recorded beside them."""
    from webcam3d.sync import pair_median_max

    r = result_static
    assert r["n_track_pairs_refined"] >= len(r["track_pairs"]) > 0
    assert 0.5 <= r["pair_median_max_px"] < pair_median_max(CONF, 1.0, 1)  # 0.5 px noise: sigma < 1 px
    assert all(p["median_px"] <= r["pair_median_max_px"] for p in r["track_pairs"])


def test_ambiguous_pair_keeps_its_failed_record_and_adds_a_candidate(data_few, result_free):
    """sync_pair below the trajectory peak ratio: status, reason and every other key as before
    (candidates off), plus `candidate` = the refined best peak (status unreliable)."""
    from dataclasses import replace

    ta, tb, fa, fb, _ = data_few
    strict = replace(CONF, min_peak_ratio_trajectory=result_free["peak_ratio"] * 1.05)
    r = sync_pair(ta, tb, fa, fb, strict, names=("cam0", "cam1"))
    r0 = sync_pair(ta, tb, fa, fb, replace(strict, candidates=False), names=("cam0", "cam1"))
    assert r["status"] == r0["status"] == "failed" and r["reason"] == r0["reason"]
    assert set(r) - set(r0) == {"candidate"} and set(r0) <= set(r)
    assert r["peak_ratio"] == r0["peak_ratio"] and r["score_curve"]["offset_s"].tolist() == r0["score_curve"]["offset_s"].tolist()
    c = r["candidate"]
    assert c["status"] == "unreliable" and c["reason"] == r["reason"]
    assert c["b"] == pytest.approx(result_free["b"], abs=1e-6) and c["a"] == pytest.approx(result_free["a"])
    assert c["peak_ratio"] == pytest.approx(result_free["peak_ratio"])
