"""Tests of webcam3d.verification on synthetic correspondences with known F."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from webcam3d.camera import Camera, Intrinsics, Pose, fundamental_from_cameras
from webcam3d.geometry import sampson_distance
from webcam3d.verification import (
    ReliabilityConf,
    VerifyConf,
    bootstrap_stability,
    contested_parallax,
    coverage,
    estimate_fundamental,
    log10_nfa,
    verify_matches,
    verify_points,
)

W, H = 1280, 720


def _cams(k: float = 0.0):
    intr = Intrinsics.centred(W, H, 1000.0, k)
    a = Camera("a", intr, Pose.look_at([0, -20, 5], [0, 0, 0]))
    b = Camera("b", intr, Pose.look_at([12, -16, 6], [0, 0, 0]))
    return a, b


def _scene(n_in=300, n_out=300, noise=0.5, k=0.0, seed=0, clustered=False):
    """Inliers: projections of random 3D points (+ Gaussian noise px); outliers: random pixel
    pairs. Returns xa, xb (distorted px), truth inlier mask, true F (undistorted px), cams."""
    rng = np.random.default_rng(seed)
    a, b = _cams(k)
    spread = 0.4 if clustered else 6.0
    X = rng.uniform(-spread, spread, (4 * n_in, 3)) + ([3.0, 1.0, 1.0] if clustered else 0.0)
    ua, _ = a.project(X)
    ub, _ = b.project(X)
    vis = a.in_image(ua, 2) & b.in_image(ub, 2)
    ua, ub = ua[vis][:n_in], ub[vis][:n_in]
    ua = ua + rng.normal(0, noise, ua.shape)
    ub = ub + rng.normal(0, noise, ub.shape)
    oa = rng.uniform([0, 0], [W, H], (n_out, 2))
    ob = rng.uniform([0, 0], [W, H], (n_out, 2))
    xa, xb = np.vstack([ua, oa]), np.vstack([ub, ob])
    truth = np.r_[np.ones(len(ua), bool), np.zeros(n_out, bool)]
    perm = rng.permutation(len(xa))
    return xa[perm], xb[perm], truth[perm], fundamental_from_cameras(a, b), (a, b)


def _table(xa, xb):
    return pd.DataFrame({"xa": xa[:, 0], "ya": xa[:, 1], "xb": xb[:, 0], "yb": xb[:, 1], "score": np.ones(len(xa))})


@pytest.mark.parametrize("est", ["ransac", "magsac"])
def test_recovers_known_f_with_outliers(est):
    xa, xb, truth, F_true, _ = _scene(seed=1)
    v = verify_points(xa, xb, (W, H), (W, H), VerifyConf(estimator=est, threshold_px=1.5))
    assert v.F.shape == (3, 3) and v.inliers.shape == (len(xa),) and v.inliers.dtype == bool
    assert v.status == "ok", v.reason
    precision = np.mean(truth[v.inliers])
    recall = np.mean(v.inliers[truth])
    assert precision > 0.97 and recall > 0.8
    # estimated F explains the true inliers like the true F does
    assert np.median(sampson_distance(v.F, xa[truth], xb[truth])) < 1.5
    assert 0.0 < v.confidence <= 1.0


def test_magsac_not_worse_than_ransac_on_noisy_data():
    scores = {}
    for est in ("ransac", "magsac"):
        err = []
        for seed in range(4):
            xa, xb, truth, F_true, _ = _scene(n_in=200, n_out=400, noise=1.5, seed=10 + seed)
            v = verify_points(xa, xb, (W, H), (W, H), VerifyConf(estimator=est, threshold_px=3.0,
                                                                 reliability=ReliabilityConf(n_bootstrap=2)))
            # distance of the noise-free geometry: error of F on the true inliers
            err.append(np.median(sampson_distance(v.F, xa[truth], xb[truth])))
        scores[est] = np.mean(err)
    assert scores["magsac"] <= scores["ransac"] * 1.1, scores


def test_undistortion_with_calibration():
    k = -0.25
    xa, xb, truth, F_true, (a, b) = _scene(k=k, seed=2, noise=0.3)
    m = _table(xa, xb)
    out, rec = verify_matches(m, (W, H), (W, H), VerifyConf(), a.intrinsics, b.intrinsics)
    assert rec["frame"] == "undistorted" and rec["status"] == "ok"
    assert list(out.columns[:5]) == ["xa", "ya", "xb", "yb", "score"]
    # output matches stay in distorted pixels (subset of the input rows)
    assert np.isin(out["xa"].to_numpy(), m["xa"].to_numpy()).all()
    F = np.asarray(rec["F"])
    ua, ub = a.intrinsics.undistort_pixels(xa[truth]), b.intrinsics.undistort_pixels(xb[truth])
    assert np.median(sampson_distance(F, ua, ub)) < 1.0
    # without the calibration, raw pixels: fewer inliers under strong distortion
    out_raw, rec_raw = verify_matches(m, (W, H), (W, H), VerifyConf())
    assert rec_raw["frame"] == "distorted" and rec_raw["intrinsics_a"] is None
    assert rec_raw["n_inliers"] < rec["n_inliers"]


def test_clustered_inliers_are_unreliable():
    xa, xb, truth, _, _ = _scene(n_in=80, n_out=150, clustered=True, seed=3)
    v = verify_points(xa, xb, (W, H), (W, H), VerifyConf())
    assert v.status == "unreliable"
    assert "clustered" in v.reason


def test_pure_outliers_are_not_ok():
    rng = np.random.default_rng(4)
    xa, xb = rng.uniform([0, 0], [W, H], (400, 2)), rng.uniform([0, 0], [W, H], (400, 2))
    for est in ("ransac", "magsac"):
        v = verify_points(xa, xb, (W, H), (W, H), VerifyConf(estimator=est))
        assert v.status in ("unreliable", "failed"), (est, v.reason)
        assert v.confidence < 0.5


def test_no_overlap_gives_failed_empty_result():
    m = _table(np.zeros((3, 2)) + 10, np.zeros((3, 2)) + 20)
    out, rec = verify_matches(m, (W, H), (W, H), VerifyConf())
    assert rec["status"] == "failed" and "tentative" in rec["reason"]
    assert len(out) == 0 and rec["F"] is None and rec["n_inliers"] == 0
    empty = m.iloc[:0]
    out, rec = verify_matches(empty, (W, H), (W, H), VerifyConf())
    assert rec["status"] == "failed" and len(out) == 0
    assert list(out.columns[:5]) == ["xa", "ya", "xb", "yb", "score"]


def test_swapping_cameras_transposes_f():
    xa, xb, truth, _, _ = _scene(seed=5)
    v = verify_points(xa, xb, (W, H), (W, H), VerifyConf(estimator="ransac"))
    w = verify_points(xb, xa, (W, H), (W, H), VerifyConf(estimator="ransac"))
    d1 = sampson_distance(v.F, xa[truth], xb[truth])
    d2 = sampson_distance(w.F.T, xa[truth], xb[truth])
    assert np.median(d1) < 1.5 and np.median(d2) < 1.5


def test_nfa_and_coverage_helpers():
    assert log10_nfa(1000, 200, 1.5, (W, H)) < -50
    assert log10_nfa(1000, 12, 1.5, (W, H)) > 0
    assert log10_nfa(5, 3, 1.5, (W, H)) == np.inf
    full = np.repeat(np.array([[0, 0], [W, 0], [W, H], [0, H]], float), 2, axis=0)
    hull, cells = coverage(full, (W, H), grid=4)
    assert hull == pytest.approx(1.0) and cells == 4
    assert coverage(np.zeros((0, 2)), (W, H)) == (0.0, 0)


def test_errors():
    with pytest.raises(ValueError):
        VerifyConf(estimator="lmeds")
    with pytest.raises(ValueError):
        VerifyConf(threshold_px=0)
    with pytest.raises(ValueError):
        verify_points(np.zeros((10, 2)), np.zeros((9, 2)), (W, H), (W, H), VerifyConf())
    F, mask = estimate_fundamental(np.zeros((5, 2)), np.zeros((5, 2)), VerifyConf())
    assert F is None and mask.shape == (5,) and not mask.any()


def test_deterministic():
    xa, xb, _, _, _ = _scene(seed=6)
    conf = VerifyConf(reliability=ReliabilityConf(n_bootstrap=3))
    v1, v2 = verify_points(xa, xb, (W, H), (W, H), conf), verify_points(xa, xb, (W, H), (W, H), conf)
    assert np.array_equal(v1.inliers, v2.inliers) and np.allclose(v1.F, v2.F)


def test_main_writes_valid_outputs_and_uses_calibration(tmp_path):
    import cv2

    from webcam3d import io, schemas
    from webcam3d.verification import conf_from_dict, intrinsics_from_calib, main, summary_table

    k = -0.2
    xa, xb, truth, _, (a, b) = _scene(k=k, seed=7, noise=0.3)
    m = _table(xa, xb)
    io.write_table(m, tmp_path / "matches.parquet", schemas.MATCHES)
    img = np.full((H, W, 3), 100, np.uint8)
    cv2.imwrite(str(tmp_path / "a.png"), img)
    cv2.imwrite(str(tmp_path / "b.png"), img)
    for cam, name in ((a, "ca"), (b, "cb")):
        io.write_json({"status": "ok", "f": cam.intrinsics.f, "cx": cam.intrinsics.cx, "cy": cam.intrinsics.cy, "k": k},
                      tmp_path / f"{name}.json")
    pair = tmp_path / "pairs" / "a__b"
    out = main({"threshold_px": 1.5}, "magsac", tmp_path / "matches.parquet", tmp_path / "a.png", tmp_path / "b.png",
               pair / "verified_learned_magsac.parquet", pair / "verified_learned_magsac.json",
               pair / "verified_learned_magsac.png", tmp_path / "ca.json", tmp_path / "cb.json")
    rec = io.read_json(pair / "verified_learned_magsac.json")
    assert rec["frame"] == "undistorted" and rec["status"] == "ok" and rec["calibration"]
    assert len(io.read_table(out, schemas.MATCHES)) == rec["n_inliers"]
    assert (pair / "verified_learned_magsac.png").is_file()
    # calibration switched off, or a failed calibration -> raw pixels
    main({"use_calibration": False}, "ransac", tmp_path / "matches.parquet", tmp_path / "a.png", tmp_path / "b.png",
         pair / "verified_learned_ransac.parquet", pair / "verified_learned_ransac.json", None,
         tmp_path / "ca.json", tmp_path / "cb.json")
    assert io.read_json(pair / "verified_learned_ransac.json")["frame"] == "distorted"
    assert intrinsics_from_calib({"status": "failed", "f": 1.0, "cx": 0, "cy": 0, "k": 0}, (W, H)) is None
    assert intrinsics_from_calib({"status": "ok", "f": None, "cx": 0, "cy": 0, "k": 0}, (W, H)) is None
    assert conf_from_dict({"threshold_px": 2.0, "reliability": {"min_inliers": 30}}, "ransac").reliability.min_inliers == 30
    table = summary_table(sorted(pair.glob("verified_*.json")))
    schemas.MATCHING_SUMMARY.validate(table)
    assert set(table["estimator"]) == {"ransac", "magsac"} and set(table["pair"]) == {"a__b"}
    assert set(table["f_status"]) <= {"ok", "degenerate", "unstable", "none"}
    assert {"f_status", "f_reason", "H", "homography_fraction", "zero_parallax"} <= set(rec)


# SIFT-mutual tentative matches of a harbour twin (backgrounds 1280x720 and 960x540): xa, ya,
# xb, yb (distorted px) and whether the true cameras accept the match (Sampson < 2 px). Sky
# points at infinity (one homography) plus a row of harbour features along the horizon, which
# the epipolar lines run along: MAGSAC++ finds an F with as many inliers as the true one that
# takes 3 wrong horizon matches (90 % precision).
HARBOUR_SIFT = np.array([
    [608.51, 88.45, 658.90, 119.54, 1],
    [625.41, 122.81, 671.51, 139.68, 1],
    [1092.29, 458.51, 832.36, 343.82, 0],
    [1170.11, 446.68, 420.32, 332.53, 0],
    [951.69, 170.07, 883.09, 161.96, 1],
    [486.97, 185.23, 596.04, 182.31, 1],
    [328.57, 136.16, 496.62, 156.20, 1],
    [580.80, 115.65, 643.10, 137.08, 1],
    [425.14, 46.53, 541.32, 100.84, 1],
    [933.18, 74.40, 856.77, 101.20, 1],
    [833.83, 180.23, 807.82, 169.07, 1],
    [430.56, 257.36, 582.14, 227.11, 0],
    [402.30, 457.96, 888.82, 342.44, 0],
    [1135.29, 449.74, 859.07, 337.15, 0],
    [1034.85, 16.06, 909.17, 63.81, 1],
    [874.94, 101.61, 815.69, 121.11, 1],
    [266.80, 445.68, 321.57, 334.22, 1],
    [479.61, 108.92, 580.40, 137.11, 1],
    [697.21, 210.54, 736.62, 192.47, 1],
    [401.13, 44.89, 525.60, 100.96, 1],
    [275.66, 444.63, 326.37, 333.58, 1],
    [637.70, 233.61, 689.19, 208.79, 1],
    [407.05, 105.65, 537.16, 136.58, 1],
    [439.15, 479.28, 563.04, 356.33, 1],
    [1100.28, 439.44, 836.44, 327.80, 1],
    [448.80, 478.93, 566.90, 355.80, 1],
    [833.02, 119.96, 798.25, 133.11, 1],
    [973.27, 52.99, 878.64, 87.39, 1],
    [796.17, 95.71, 769.48, 119.58, 1],
    [857.93, 72.00, 803.79, 102.77, 1],
    [148.29, 475.48, 256.10, 351.55, 1],
    [273.13, 488.93, 490.32, 355.79, 0],
    [547.95, 189.83, 635.50, 179.52, 0],
    [769.13, 87.97, 753.72, 114.40, 1],
    [150.38, 494.51, 257.37, 359.40, 1],
    [662.10, 477.11, 559.56, 352.66, 1],
    [402.30, 457.96, 331.42, 344.14, 0],
    [750.20, 115.54, 534.64, 17.94, 0],
    [110.63, 189.49, 387.29, 37.19, 0],
    [397.79, 74.98, 529.19, 118.15, 1],
    [882.83, 491.73, 251.20, 358.49, 0],
    [407.85, 64.14, 535.32, 111.87, 1],
])


def test_ambiguous_parallax_is_unreliable_and_not_verified():
    xa, xb, truth = HARBOUR_SIFT[:, :2], HARBOUR_SIFT[:, 2:4], HARBOUR_SIFT[:, 4].astype(bool)
    v = verify_points(xa, xb, (1280, 720), (960, 540), VerifyConf(estimator="magsac"))
    assert v.status == "unreliable" and "F ambiguous" in v.reason, v.reason
    c = v.checks
    assert c["n_parallax"] >= 5 and c["contested_share"] >= 0.5
    assert c["n_inliers"] == v.n_inliers < c["n_inliers_estimator"]
    # what stays verified is what every plausible F accepts: the sky homography and stable points
    assert v.n_inliers >= 15 and np.mean(truth[v.inliers]) >= 0.95
    # without the ambiguity gate and the confirmation the estimator's inliers pass with wrong matches
    off = VerifyConf(estimator="magsac", reliability=ReliabilityConf(max_contested_parallax=1.01, min_confirm_frequency=0.0))
    w = verify_points(xa, xb, (1280, 720), (960, 540), off)
    assert w.n_inliers == c["n_inliers_estimator"] and np.mean(truth[w.inliers]) < 0.95


def test_bootstrap_frequency_and_contested_parallax():
    xa, xb, truth, _, _ = _scene(n_in=150, n_out=150, seed=6)
    conf = VerifyConf()
    F, inl = estimate_fundamental(xa, xb, conf)
    b = bootstrap_stability(xa, xb, inl, conf, F, (W, H), (W, H))
    f = b["frequency"]
    assert f.shape == (len(xa),) and f.min() >= 0.0 and f.max() <= 1.0
    assert np.median(f[truth]) >= 0.9 and np.median(f[~truth]) <= 0.1  # true matches accepted by nearly all
    # no homography given: every inlier is a parallax inlier; contested = frequency below stable_frequency
    freq = np.where(np.arange(len(xa)) % 2 == 0, 1.0, 0.5)
    c = contested_parallax(xa, xb, inl, freq, None, conf)
    assert c["n_parallax"] == inl.sum() and c["n_contested"] == np.sum(inl & (freq < 0.8))
    assert c["mask"].dtype == bool and not (c["mask"] & ~inl).any()
    # with the identity homography of identical points nothing is parallax
    c = contested_parallax(xa, xa, inl, freq, np.eye(3), conf)
    assert c["n_parallax"] == 0 and c["contested_share"] is None
    # no resampling: everything confirmed (frequency 1)
    b0 = bootstrap_stability(xa, xb, inl, VerifyConf(reliability=ReliabilityConf(n_bootstrap=0)), F, (W, H), (W, H))
    assert (b0["frequency"] == 1.0).all()


def test_summary_table_lists_pairs_without_images():
    from webcam3d import schemas
    from webcam3d.sources import NO_IMAGES
    from webcam3d.verification import summary_table

    table = summary_table([], without_images={"a__t0": ["t0"], "t0__t1": ["t0", "t1"]})
    schemas.MATCHING_SUMMARY.validate(table)
    assert len(table) == 2 * 4 and set(table["status"]) == {NO_IMAGES}
    assert (table[["tentative", "verified"]] == 0).all().all()
    assert set(table[table.pair == "t0__t1"]["reason"]) == {"t0, t1 supply only tracks: no image to match"}
