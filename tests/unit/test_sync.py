"""Tests of webcam3d.sync on synthetic 3D trajectories projected through camera.py."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_sync import project_tracks, scene, two_cameras  # noqa: E402

from webcam3d.camera import fundamental_from_cameras  # noqa: E402
from webcam3d.sync import (  # noqa: E402
    SyncConf,
    fit_segments,
    invert_pair,
    sample_segments,
    sampson_signed,
    solve_cameras,
    sync_pair,
)

CONF = SyncConf(search_range_s=130.0, check_static=False)  # the static-F vetting has its own test


@pytest.fixture(scope="module")
def data():
    return scene(seed=0, offset_s=37.37)


@pytest.fixture(scope="module")
def result_static(data):
    ta, tb, fa, fb, _ = data
    ca, cb = two_cameras()
    return sync_pair(ta, tb, fa, fb, CONF, F=fundamental_from_cameras(ca, cb), names=("cam0", "cam1"))


@pytest.fixture(scope="module")
def data_few():
    """Few simultaneous objects: the trajectory-only mode (no static F) needs a correct-pair
    fraction of the pooled correspondences of roughly 1 / (tracks of b visible at once) >= 0.2."""
    return scene(seed=0, n_common=4, n_extra=1, offset_s=-23.71)


@pytest.fixture(scope="module")
def result_free(data_few):
    ta, tb, fa, fb, _ = data_few
    return sync_pair(ta, tb, fa, fb, CONF, names=("cam0", "cam1"))


def _check_accuracy(r, truth, tol_frames=0.5):
    """Mapping error over the sequence below tol_frames (frames of b, 15 fps; 0.5 px noise)."""
    assert r["status"] == "ok", r["reason"]
    assert abs(r["a"] / truth["a"] - 1) < 1e-3
    # error of the mapping over the whole sequence, frames of camera b (the slower one here)
    fa = np.arange(0, 1500)
    err = np.abs(r["a"] * fa + r["b"] - (truth["a"] * fa + truth["b"]))
    assert err.max() < tol_frames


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


def test_fit_segments_shapes_and_errors(data):
    ta, _, fa, _, _ = data
    segs = fit_segments(ta, fa, CONF)
    assert len(segs) >= ta.track_id.nunique() - 1
    s = sample_segments(segs, 5.0)
    assert s.xy.shape == (len(s.t), 2) and len(s.seg) == len(s.t)
    with pytest.raises(ValueError):
        fit_segments(ta, 0.0, CONF)
    # gaps split tracks
    one = ta[ta.track_id == ta.track_id.iloc[0]]
    gap = pd.concat([one.iloc[: len(one) // 3], one.iloc[2 * len(one) // 3:]])
    assert len(fit_segments(gap, fa, SyncConf(max_gap_s=0.5, min_track_s=0.5))) == 2


def test_sampson_signed_matches_camera():
    from webcam3d.camera import sampson_distance

    rng = np.random.default_rng(0)
    F = rng.normal(size=(3, 3))
    xa, xb = rng.uniform(0, 500, (20, 2)), rng.uniform(0, 500, (20, 2))
    np.testing.assert_allclose(np.abs(sampson_signed(F, xa, xb)), sampson_distance(F, xa, xb), rtol=1e-10)


def _pair(rate, offset, s_rate=1e-6, s_off=1e-3):
    return dict(status="ok", rate=rate, offset_s=offset, sigma_rate=s_rate, sigma_offset_s=s_off, tau_mid_a=10.0)


def test_solve_cameras_chain_and_cycles():
    # true clocks: T = A_i tau_i + B_i
    A = {"c0": 1.0, "c1": 1.001, "c2": 0.999}
    B = {"c0": 0.0, "c1": 12.5, "c2": -40.0}
    fps = {"c0": 30.0, "c1": 25.0, "c2": 15.0}

    def rel(i, j):  # tau_j = rate tau_i + offset
        return _pair(A[i] / A[j], (B[i] - B[j]) / A[j])

    pairs = {("c0", "c1"): rel("c0", "c1"), ("c0", "c2"): rel("c0", "c2"), ("c1", "c2"): rel("c1", "c2")}
    out = solve_cameras(["c0", "c1", "c2"], fps, pairs)
    assert out["status"] == "ok"
    for c in A:
        assert out["cameras"][c]["alpha"] == pytest.approx(A[c] / fps[c], rel=1e-9)
        assert out["cameras"][c]["beta"] == pytest.approx(B[c], abs=1e-6)
    assert len(out["cycle_residuals"]) == 1 and abs(out["cycle_residuals"][0]["offset_residual_s"]) < 1e-9
    # a wrong pair is detected by the cycle and dropped
    bad = dict(pairs)
    bad[("c1", "c2")] = _pair(pairs[("c1", "c2")]["rate"], pairs[("c1", "c2")]["offset_s"] + 3.0)
    out = solve_cameras(["c0", "c1", "c2"], fps, bad)
    assert abs(out["cycle_residuals"][0]["offset_residual_s"]) == pytest.approx(3.0, abs=1e-6) or out["pairs_rejected"]
    # missing link: camera fails, not invented
    out = solve_cameras(["c0", "c1", "c2"], fps, {("c0", "c1"): pairs[("c0", "c1")]})
    assert out["cameras"]["c2"]["status"] == "failed" and out["status"] == "unreliable"


def test_wrong_static_F_falls_back_to_trajectories(data_few):
    """A static F that does not explain the tracks is not trusted: trajectory models take over."""
    ta, tb, fa, fb, truth = data_few
    rng = np.random.default_rng(1)
    F_bad = rng.normal(size=(3, 3))
    r = sync_pair(ta, tb, fa, fb, SyncConf(search_range_s=130.0, check_static=True), F=F_bad)
    assert r["static_F_given"] and r["F_source"] == "trajectories"
    _check_accuracy(r, truth)


def test_main_pair_and_dataset_files(tmp_path, data):
    from webcam3d import io, schemas
    from webcam3d.sync import main_dataset, main_pair

    ta, tb, fa, fb, truth = data
    paths = {}
    for cam, t, fps in (("cam0", ta, fa), ("cam1", tb, fb)):
        paths[cam] = (io.write_table(t, tmp_path / cam / "tracks.parquet", schemas.TRACKS),
                      io.write_json({"width": 1280, "height": 720, "fps": fps, "frames": 9000}, tmp_path / cam / "camera.json"))
    ca, cb = two_cameras()
    ver = io.write_json({"status": "ok", "F": fundamental_from_cameras(ca, cb), "frame": "distorted"}, tmp_path / "v.json")
    out = tmp_path / "pairs" / "cam0__cam1"
    rec = main_pair({"search_range_s": 130.0, "check_static": True}, paths["cam0"][0], paths["cam1"][0], paths["cam0"][1], paths["cam1"][1],
                    ver, out / "sync.json", out / "sync.png", names=("cam0", "cam1"))
    assert rec["status"] == "ok" and rec["F_source"] == "static"
    assert (out / "sync.png").stat().st_size > 1000
    assert io.read_json(out / "sync.json")["b"] == pytest.approx(rec["b"])
    ds = main_dataset([out / "sync.json"], {"cam0": paths["cam0"][1], "cam1": paths["cam1"][1]}, ["cam0", "cam1"],
                      tmp_path / "sync.json")
    c1 = ds["cameras"]["cam1"]
    # frame j of cam1 at t = alpha j + beta on cam0's clock: truth t0_b = -offset
    assert c1["alpha"] == pytest.approx(1 / fb, rel=1e-3)
    assert c1["beta"] == pytest.approx(-37.37, abs=0.5 / fb)


@pytest.mark.slow
def test_trajectory_only_many_objects():
    """12 objects at once plus 4 unmatched per camera, no static F: track-pair H hypotheses."""
    ta, tb, fa, fb, truth = scene(seed=4, n_common=12, n_extra=4, duration=120.0)
    r = sync_pair(ta, tb, fa, fb, CONF)
    _check_accuracy(r, truth)
    got = {(p["track_a"], p["track_b"]) for p in r["track_pairs"]}
    assert len(got) >= 8 and len(got & set(truth["common"])) / len(got) >= 0.9


def _two_view_record(ca, cb, status="unreliable"):
    """A calib_two_view.json-like record of cameras ca, cb: F on undistorted pixels, k_pix, no focal."""
    rec = {"status": status, "reason": "focal from F unstable", "F": fundamental_from_cameras(ca, cb), "n_inliers": 500}
    for side, c in (("a", ca), ("b", cb)):
        i = c.intrinsics
        rec |= {f"k_pix_{side}": i.k / i.f**2, f"cx_{side}": i.cx, f"cy_{side}": i.cy, f"f_{side}": None}
    return rec


def test_two_view_undistortion_convention():
    """The two-view k_pix map equals the true camera's undistort_pixels whatever the focal guess."""
    from webcam3d.camera import Camera, Intrinsics
    from webcam3d.sync import two_view_undistortion

    ca0, cb0 = two_cameras()
    ca = Camera("cam0", Intrinsics.centred(1280, 720, 900.0, k=-0.35), ca0.pose)
    cb = Camera("cam1", Intrinsics.centred(1280, 720, 1100.0, k=-0.2), cb0.pose)
    rec = _two_view_record(ca, cb)
    ia, ib, F, note = two_view_undistortion(rec, ((1280, 720), (1280, 720)))
    assert ia is not None and "two-view" in note and F.shape == (3, 3)
    uv = np.random.default_rng(0).uniform([0, 0], [1280, 720], (200, 2))
    np.testing.assert_allclose(ia.undistort_pixels(uv), ca.intrinsics.undistort_pixels(uv), atol=1e-9)
    np.testing.assert_allclose(ib.undistort_pixels(uv), cb.intrinsics.undistort_pixels(uv), atol=1e-9)
    assert ia.f == 640.0  # focal guess: the scale, since the record's focal is missing
    # with a focal in the record, the same map
    ia2, *_ = two_view_undistortion(rec | {"f_a": 1500.0}, ((1280, 720), (1280, 720)))
    assert ia2.f == 1500.0
    np.testing.assert_allclose(ia2.undistort_pixels(uv), ca.intrinsics.undistort_pixels(uv), atol=1e-9)
    # unusable records: None and a reason
    for bad in (rec | {"n_inliers": 12}, rec | {"F": None}, {k: v for k, v in rec.items() if k != "k_pix_b"},
                rec | {"k_pix_a": float("nan")}, None):
        out = two_view_undistortion(bad, ((1280, 720), (1280, 720)))
        assert out[0] is None and isinstance(out[3], str) and out[3]


def test_main_pair_two_view_undistorts_distorted_tracks(tmp_path, data):
    """Strongly distorted tracks, calib_single failed, a two-view record (F + k_pix, focal
    unreliable): sync undistorts with its k's, uses its F and finds the offset."""
    from webcam3d import io, schemas
    from webcam3d.camera import Camera, Intrinsics, distort_normalized
    from webcam3d.sync import main_pair

    ta, tb, fa, fb, truth = data
    ca0, cb0 = two_cameras()
    ks = {"cam0": -0.45, "cam1": -0.3}
    cams = {c.name: Camera(c.name, Intrinsics.centred(1280, 720, c.intrinsics.f, k=ks[c.name]), c.pose) for c in (ca0, cb0)}
    paths = {}
    for cam, t, fps in (("cam0", ta, fa), ("cam1", tb, fb)):
        i = cams[cam].intrinsics
        xu = (t[["x", "y"]].to_numpy(float) - [i.cx, i.cy]) / i.f
        xd = distort_normalized(xu, i.k) * i.f + [i.cx, i.cy]  # the pinhole tracks, distorted
        td = t.assign(x=xd[:, 0], y=xd[:, 1]).dropna(subset=["x", "y"])
        paths[cam] = (io.write_table(td, tmp_path / cam / "tracks.parquet", schemas.TRACKS),
                      io.write_json({"width": 1280, "height": 720, "fps": fps, "frames": 9000}, tmp_path / cam / "camera.json"))
        io.write_json({"status": "failed", "reason": "no lines", "f": None, "k": None}, tmp_path / cam / "calib_single.json")
    two = io.write_json(_two_view_record(cams["cam0"], cams["cam1"]), tmp_path / "calib_two_view.json")
    out = tmp_path / "pairs" / "cam0__cam1"
    rec = main_pair({"search_range_s": 130.0, "check_static": False}, paths["cam0"][0], paths["cam1"][0],
                    paths["cam0"][1], paths["cam1"][1], None, out / "sync.json", out / "sync.png", names=("cam0", "cam1"),
                    calib_a=tmp_path / "cam0" / "calib_single.json", calib_b=tmp_path / "cam1" / "calib_single.json",
                    calib_two_view=two)
    assert rec["undistortion_source"] == "calib_two_view" and rec["pixels"] == "undistorted"
    assert rec["F_source"] == "static"
    _check_accuracy(rec, truth)
    # switched off: raw distorted pixels, no static F
    rec2 = main_pair({"search_range_s": 130.0, "check_static": False, "models": ["F"]}, paths["cam0"][0], paths["cam1"][0],
                     paths["cam0"][1], paths["cam1"][1], None, out / "sync2.json", out / "sync2.png", names=("cam0", "cam1"),
                     calib_two_view=two, use_two_view=False)
    assert rec2["undistortion_source"] == "none" and rec2["F_source"] == "trajectories"


def test_two_view_planar_scene_keeps_only_distortion():
    """A nearly planar static scene (homography fraction above the calibration's limit): the
    two-view F is ill-conditioned, so only the undistortion is used."""
    from webcam3d.sync import two_view_undistortion

    ca, cb = two_cameras()
    rec = _two_view_record(ca, cb) | {"homography_fraction": 0.99, "conf": {"max_homography_fraction": 0.85}}
    ia, ib, F, note = two_view_undistortion(rec, ((1280, 720), (1280, 720)))
    assert ia is not None and ib is not None and F is None and "ill-conditioned" in note
    ia, ib, F, note = two_view_undistortion(rec | {"homography_fraction": 0.5}, ((1280, 720), (1280, 720)))
    assert F is not None


def test_trajectory_only_models_need_their_own_clearer_peak(result_free, data_few, result_static, data):
    """min_peak_ratio_trajectory gates F/H fitted to the trajectories alone (a free model also
    fits chance pairings: newyork passed at 1.31 with a wrong offset); a static F is judged by
    min_peak_ratio only."""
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


def _line_objects(direction, n, rng):
    """n objects moving at 1.5-3 m/s along a fixed horizontal direction (constant height)."""
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    objs = []
    for o in range(n):
        p0 = np.r_[rng.uniform(-8, 8, 2), rng.uniform(0.5, 3.0)]
        v = rng.uniform(1.5, 3.0) * rng.choice([-1, 1])
        objs.append((o, 0.0, 30.0, lambda t, p0=p0, v=v: p0 + np.outer(t, d * v)))
    return objs


def test_epipolar_motion_across_and_along():
    """Objects moving parallel to the baseline stay on their epipolar lines (no F can fix the
    offset from them): epipolar_motion measures ~0 px/s across; motion across the baseline does not."""
    from webcam3d.sync import epipolar_motion

    ca, cb = two_cameras()
    F = fundamental_from_cameras(ca, cb)
    base = cb.pose.centre - ca.pose.centre
    base[2] = 0.0  # horizontal part of the baseline (the cameras' heights differ by 3 m)
    perp = np.array([-base[1], base[0], 0.0])
    out = {}
    for name, d in (("parallel", cb.pose.centre - ca.pose.centre), ("perpendicular", perp)):
        rng = np.random.default_rng(3)
        objs = _line_objects(d, 6, rng)
        ta = project_tracks(ca, 15.0, 0.0, 450, objs, rng, noise_px=0.0)
        tb = project_tracks(cb, 15.0, 0.0, 450, objs, rng, noise_px=0.0, id_offset=100)
        sa = sample_segments(fit_segments(ta, 15.0, CONF), CONF.sample_hz)
        out[name] = epipolar_motion(sa, fit_segments(tb, 15.0, CONF), 1.0, 0.0, F, CONF)
    par, per = out["parallel"], out["perpendicular"]
    assert par["n"] > 100 and per["n"] > 100
    assert par["across_px_s"] < 0.02 * par["along_px_s"], par
    assert per["across_share"] > 0.3, per


def test_correspondences_per_offset_equals_correspondences(data_few):
    """The chunked grid version returns exactly the rows of `correspondences` at every offset."""
    from webcam3d.sync import _correspondences_per_offset, correspondences

    ta, tb, fa, fb, _ = data_few
    sa = sample_segments(fit_segments(ta, fa, CONF), CONF.sample_hz)
    sb = fit_segments(tb, fb, CONF)
    offs = np.arange(-150, 151) * 0.2
    n = 0
    for j, i, k, xb in _correspondences_per_offset(sa, sb, offs, 1.0002, chunk=37):
        i2, k2, x2 = correspondences(sa, sb, 1.0002, offs[j])
        assert np.array_equal(i, i2) and np.array_equal(k, k2) and np.array_equal(xb, x2)
        n += 1
    assert n == len(offs)


def test_model_order_most_constrained_first():
    """H (point to point) is searched before F (point to line); unknown kinds last, order kept."""
    from webcam3d.sync import model_order

    assert model_order(SyncConf(models=("F", "H"))) == ["H", "F"]
    assert model_order(SyncConf(models=("F",))) == ["F"]
    assert model_order(SyncConf(models=())) == []


def test_associate_is_the_best_candidate_per_sample(data_few):
    """_associate (with and without `allowed`) returns, per sample of a, the smallest-distance
    candidate of `correspondences` (first in row order on ties), in ascending sample order."""
    from webcam3d.sync import _associate, correspondences, model_distance

    ta, tb, fa, fb, _ = data_few
    sa = sample_segments(fit_segments(ta, fa, CONF), CONF.sample_hz)
    sb = fit_segments(tb, fb, CONF)
    ca, cb = two_cameras()
    F = fundamental_from_cameras(ca, cb)
    tracks_a, tracks_b = np.unique(sa.track), sorted({s.track_id for s in sb})
    allowed = {(int(tracks_a[0]), int(tracks_b[0])), (int(tracks_a[1]), int(tracks_b[1]))}
    for al in (None, allowed):
        i, k, xb, d = _associate(sa, sb, 1.0, -23.71, F, "F", al)
        i0, k0, x0 = correspondences(sa, sb, 1.0, -23.71)
        tid = np.array([s.track_id for s in sb])
        if al is not None:
            keep = np.array([(int(sa.track[a]), int(tid[b])) in al for a, b in zip(i0, k0)], bool)
            i0, k0, x0 = i0[keep], k0[keep], x0[keep]
        d0 = model_distance("F", F, sa.xy[i0], x0)
        assert np.array_equal(i, np.unique(i0))
        for n_, s in enumerate(i):
            m = np.flatnonzero(i0 == s)
            assert k[n_] == k0[m[np.argmin(d0[m])]] and d[n_] == d0[m].min()


def test_grid_correspondences_min_rows_drops_short_pairs_only(data_few):
    """min_rows keeps exactly the rows of (offset, segment a, segment b) triples with >= min_rows rows."""
    from webcam3d.sync import _grid_correspondences

    ta, tb, fa, fb, _ = data_few
    sa = sample_segments(fit_segments(ta, fa, CONF), 1.0)
    sb = fit_segments(tb, fb, CONF)
    offs = np.arange(-100, 101) * 0.2
    full = {kb: (i, j, x) for kb, i, j, x in _grid_correspondences(sa, sb, offs, 1.0)}
    some_dropped = False
    for kb, i, j, x in _grid_correspondences(sa, sb, offs, 1.0, min_rows=5):
        i0, j0, x0 = full[kb]
        _, inv, cnt = np.unique(j0 * 1000 + sa.seg[i0], return_inverse=True, return_counts=True)
        m = cnt[inv] >= 5
        some_dropped |= not m.all()
        assert np.array_equal(i, i0[m]) and np.array_equal(j, j0[m]) and np.array_equal(x, x0[m])
    assert some_dropped


def test_pair_median_max_same_gaussian_multiple_for_both_residual_kinds():
    """2-D transfer residuals keep pair_median_sigmas * sigma; 1-D Sampson residuals get the same
    multiple of their Gaussian expected median (0.6745 vs 1.1774 sigma); floor 0.5 px; no sigma:
    the inlier threshold."""
    from webcam3d.sync import pair_median_max

    c = SyncConf(pair_median_sigmas=3.0)
    assert pair_median_max(c, 1.0, 2) == pytest.approx(3.0)
    assert pair_median_max(c, 1.0, 1) == pytest.approx(3.0 * 0.6745 / 1.1774)
    assert pair_median_max(c, 0.01, 1) == 0.5
    assert pair_median_max(c, float("nan"), 1) == c.inlier_px
    # Gaussian noise: the median |r| of 1-D and the median norm of 2-D residuals sit at the same
    # fraction of their bound
    rng = np.random.default_rng(0)
    m1 = np.median(np.abs(rng.normal(0, 1, 200000)))
    m2 = np.median(np.linalg.norm(rng.normal(0, 1, (200000, 2)), axis=1))
    assert m1 / pair_median_max(c, 1.0, 1) == pytest.approx(m2 / pair_median_max(c, 1.0, 2), rel=0.01)


def test_reported_pairs_drop_only_high_median_pairs():
    from webcam3d.sync import reported_pairs

    rows = [dict(track_a=1, track_b=2, median_px=0.3), dict(track_a=3, track_b=4, median_px=0.9),
            dict(track_a=5, track_b=6, median_px=1.6)]
    c = SyncConf(pair_median_sigmas=3.0)
    got = reported_pairs(rows, c, 0.5, 1)  # bound 0.859 px
    assert [r["track_a"] for r in got] == [1]
    assert [r["track_a"] for r in reported_pairs(rows, c, 0.5, 2)] == [1, 3]  # bound 1.5 px
    assert reported_pairs([], c, 0.5, 1) == []


def test_sync_pair_reports_pairs_within_the_median_bound(result_static):
    """The reported pairs of a static-F (Sampson) record all pass the 1-D median bound; the
    refinement's pair count is recorded beside them."""
    from webcam3d.sync import pair_median_max

    r = result_static
    assert r["n_track_pairs_refined"] >= len(r["track_pairs"]) > 0
    assert 0.5 <= r["pair_median_max_px"] < pair_median_max(CONF, 1.0, 1)  # 0.5 px noise: sigma < 1 px
    assert all(p["median_px"] <= r["pair_median_max_px"] for p in r["track_pairs"])


def _four_cameras():
    """True clocks T = A_i tau_i + B_i of four cameras, and the exact pair mapping rel(i, j)."""
    A = {"c0": 1.0, "c1": 1.0005, "c2": 0.9995, "c3": 1.0}
    B = {"c0": 0.0, "c1": 12.5, "c2": -40.0, "c3": 3.25}
    fps = {"c0": 30.0, "c1": 30.0, "c2": 29.97, "c3": 25.0}

    def rel(i, j, extra_s=0.0, status="ok"):  # tau_j = rate tau_i + offset (+ an error)
        return _pair(A[i] / A[j], (B[i] - B[j]) / A[j] + extra_s) | {"status": status}
    return A, B, fps, rel


def _candidate(rec, peak_ratio=1.5):
    """A failed (ambiguous) pair record carrying rec as its candidate, as sync_pair writes it."""
    return {"status": "failed", "reason": "ambiguous offset", "candidate": rec | {"status": "unreliable",
                                                                               "peak_ratio": peak_ratio}}


def test_check_candidates_accepts_right_rejects_wrong():
    """One right and one wrong candidate among ok pairs: the right one closes its triangles, the
    wrong one (3 s off) contradicts a triangle of two ok pairs."""
    from webcam3d.sync import check_candidates

    A, B, fps, rel = _four_cameras()
    ok = {("c0", "c1"): rel("c0", "c1"), ("c1", "c2"): rel("c1", "c2"), ("c0", "c3"): rel("c0", "c3"),
          ("c2", "c3"): rel("c2", "c3")}
    cand = {("c0", "c2"): rel("c0", "c2", 0.01, "unreliable"), ("c1", "c3"): rel("c1", "c3", 3.0, "unreliable")}
    out = check_candidates(fps, ok, cand, tol_frames=1.0)
    right, wrong = out[("c0", "c2")], out[("c1", "c3")]
    assert right["accepted"] and "closes" in right["reason"]
    assert {t["via"] for t in right["triangles"]} == {"c1", "c3"}
    # 0.01 s of error is 0.3 frames at 30 fps, in every triangle
    assert all(abs(t["residual_frames"]) == pytest.approx(0.3, abs=1e-6) for t in right["triangles"])
    assert not wrong["accepted"] and "contradicts" in wrong["reason"]
    assert max(abs(t["residual_frames"]) for t in wrong["triangles"]) == pytest.approx(90.0, rel=1e-6)
    # the tolerance is in frames: 0.3 frames is too much for 0.2
    assert not check_candidates(fps, ok, cand, tol_frames=0.2)[("c0", "c2")]["accepted"]


def test_check_candidates_needs_a_triangle():
    """Two cameras (every twin): no triangle, a candidate is never accepted."""
    from webcam3d.sync import check_candidates

    A, B, fps, rel = _four_cameras()
    out = check_candidates(fps, {}, {("c0", "c1"): rel("c0", "c1", 0.0, "unreliable")})
    assert not out[("c0", "c1")]["accepted"] and out[("c0", "c1")]["triangles"] == []


def test_solve_cameras_cycle_consistent_candidates():
    """Dataset1's situation: every pair of four cameras only a candidate (peaks below the
    threshold), one of them wrong. The five right ones close triangles among themselves and sync
    every camera exactly; the wrong one is rejected and reported; two cameras stay failed."""
    A, B, fps, rel = _four_cameras()
    cams = ["c0", "c1", "c2", "c3"]
    pairs = {(a, b): _candidate(rel(a, b)) for i, a in enumerate(cams) for b in cams[i + 1:]}
    pairs[("c1", "c3")] = _candidate(rel("c1", "c3", -7.5))  # a wrong peak
    out = solve_cameras(cams, fps, pairs)
    assert out["status"] == "ok"
    assert out["pairs_accepted_by_cycles"] == ["c0__c1", "c0__c2", "c0__c3", "c1__c2", "c2__c3"]
    assert not out["candidates"]["c1__c3"]["accepted"] and "c1__c3" not in out["pairs_used"]
    for c in cams:
        assert out["cameras"][c]["alpha"] == pytest.approx(A[c] / fps[c], rel=1e-9)
        assert out["cameras"][c]["beta"] == pytest.approx(B[c], abs=1e-6)
    assert "cycle consistency" in out["cameras"]["c1"]["reason"]
    # the twins' case: one pair, a candidate only -> nothing accepted, camera failed as before
    two = solve_cameras(["c0", "c1"], fps, {("c0", "c1"): pairs[("c0", "c1")]})
    assert two["status"] == "failed" and two["cameras"]["c1"]["status"] == "failed"
    assert two["pairs_accepted_by_cycles"] == [] and not two["candidates"]["c0__c1"]["accepted"]
    plain = solve_cameras(["c0", "c1"], fps, {("c0", "c1"): {"status": "failed", "reason": "ambiguous offset"}})
    assert {k: two[k] for k in ("cameras", "status", "pairs_used")} == {k: plain[k] for k in ("cameras", "status", "pairs_used")}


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


def test_rival_on_the_best_peaks_flank_is_the_same_peak(monkeypatch):
    """One broad hill of support (sigma 1 s): the coarse rival 1.2 s from the best is refined
    towards it (to 0.9 s); closer than peak_nms_s after the fine search, it is the same peak,
    and the rival is the next one outside (2.1 s)."""
    from webcam3d import sync

    def hill(smp, segs_b, o, rate, thr, conf, F, rng, kind, coarse=False):
        o = np.asarray(o, float)
        return 100.0 * np.exp(-0.5 * o**2), [None] * len(o)

    monkeypatch.setattr(sync, "score_offsets", hill)
    conf = SyncConf(coarse_step_s=0.2, fine_step_s=0.02, peak_nms_s=1.0, n_peaks=5)
    offs = np.arange(-10.0, 10.0 + 1e-9, conf.coarse_step_s)
    r = sync._search(None, None, [], offs, 1.0, conf, None, np.random.default_rng(0), "H")
    assert abs(r["offset_s"]) < 1e-6 and r["peak_score"] == pytest.approx(100.0)
    assert abs(abs(r["second_offset_s"]) - 2.1) < 1e-6
    assert r["peak_ratio"] == pytest.approx(np.exp(0.5 * 2.1**2), rel=1e-6)
