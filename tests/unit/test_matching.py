"""Tests of webcam3d.matching: SIFT and learned matching on a synthetic textured pair with a
known homography (so every match can be checked), conventions, pooling and errors."""

from __future__ import annotations

import socket

import cv2
import numpy as np
import pandas as pd
import pytest

from webcam3d import matching as mt
from webcam3d.schemas import MATCHES


def _texture(w=320, h=240, seed=0):
    rng = np.random.default_rng(seed)
    img = np.full((h, w, 3), 128, np.uint8)
    for _ in range(250):
        c = tuple(int(v) for v in rng.integers(0, 256, 3))
        p = tuple(int(v) for v in rng.integers(0, [w, h]))
        if rng.random() < 0.5:
            cv2.circle(img, p, int(rng.integers(3, 14)), c, -1)
        else:
            q = tuple(int(v) for v in np.array(p) + rng.integers(-25, 25, 2))
            cv2.rectangle(img, p, q, c, -1)
    return cv2.GaussianBlur(img, (3, 3), 0)


H_AB = np.array([[0.95, 0.05, 12.0], [-0.04, 0.97, 8.0], [1e-5, 2e-5, 1.0]])


def _pair(w=320, h=240):
    a = _texture(w, h)
    # OpenCV warps in its own pixel convention (centres at integers); H in that convention
    b = cv2.warpPerspective(a, H_AB, (w, h), flags=cv2.INTER_LINEAR, borderValue=(128, 128, 128))
    return a, b


def _h_error(m: pd.DataFrame) -> np.ndarray:
    """Transfer error (px) of matches under the true homography, COLMAP convention in/out."""
    xa, xb = mt.matches_array(m)
    pa = cv2.perspectiveTransform((xa - 0.5).reshape(-1, 1, 2), H_AB).reshape(-1, 2) + 0.5
    return np.linalg.norm(pa - xb, axis=1)


def test_presets_and_conf():
    assert {"sift", "aliked+lightglue", "disk+lightglue"} <= set(mt.CONFS)
    assert mt.CONFS["aliked+lightglue"].learned.features == "aliked"
    assert mt.CONFS["disk+lightglue"].learned.features == "disk"
    c = mt.match_conf("sift", resolutions=(640,))
    assert c.method == "sift" and c.resolutions == (640,)
    with pytest.raises(ValueError):
        mt.match_conf("superglue")
    with pytest.raises(ValueError):
        mt.MatchConf(method="orb")
    with pytest.raises(ValueError):
        mt.MatchConf(resolutions=())


@pytest.mark.parametrize("res", [None, 200])
def test_sift_matches_are_correct_in_original_pixels(res):
    a, b = _pair()
    m, info = mt.match_images(a, b, mt.match_conf("sift", resolutions=(res,)))
    MATCHES.validate(m)
    assert info["n_matches"] == len(m) > 50 and info["seconds"] > 0
    err = _h_error(m)
    tol = 1.5 if res is None else 3.0
    assert np.median(err) < tol / 2 and np.mean(err < tol) > 0.9
    assert (m["score"].diff().dropna() <= 1e-12).all()  # sorted by score


def test_learned_matcher_smoke_offline(monkeypatch):
    """ALIKED+LightGlue on a 320 px pair with every network path disabled."""
    import torch

    def no_net(*args, **kwargs):
        raise RuntimeError("network access attempted")

    monkeypatch.setattr(torch.hub, "download_url_to_file", no_net)
    monkeypatch.setattr(torch.hub, "load_state_dict_from_url", no_net)
    monkeypatch.setattr(socket.socket, "connect", no_net)
    mt.load_learned.cache_clear()
    a, b = _pair()
    m, info = mt.match_images(a, b, mt.match_conf("aliked+lightglue", resolutions=(320,), threads=2))
    MATCHES.validate(m)
    assert info["n_keypoints_a"] > 100 and len(m) > 50
    err = _h_error(m)
    assert np.median(err) < 1.5 and np.mean(err < 3) > 0.9
    assert ((m["score"] >= 0) & (m["score"] <= 1)).all()
    assert info["torch_cpu_capability"] == mt.torch_cpu_capability()


def test_torch_cpu_kernels_pinned_before_import():
    """A fresh process that matches gets torch's AVX2 kernels on an AVX2+FMA CPU (whatever
    better ones it has: the same matches on every such machine), its default detection
    elsewhere, and a capability the user set is kept."""
    import os
    import subprocess
    import sys

    code = "from webcam3d import matching; print(matching.torch_cpu_capability())"
    env = {k: v for k, v in os.environ.items() if k != "ATEN_CPU_CAPABILITY"}
    run = lambda e: subprocess.run([sys.executable, "-c", code], env=e, capture_output=True, text=True, check=True).stdout.split()[-1]
    if mt.cpu_has_avx2_fma():
        assert run(env) == "AVX2"
    assert run(env | {"ATEN_CPU_CAPABILITY": "default"}) == "DEFAULT"


@pytest.mark.slow
def test_disk_lightglue_smoke():
    a, b = _pair()
    m, _ = mt.match_images(a, b, mt.match_conf("disk+lightglue", resolutions=(320,)))
    assert len(m) > 30 and np.median(_h_error(m)) < 2


def test_swapping_images_swaps_columns():
    a, b = _pair()
    conf = mt.match_conf("sift", sift=mt.SiftConf(mutual=True))
    m_ab, _ = mt.match_images(a, b, conf)
    m_ba, _ = mt.match_images(b, a, conf)
    key = lambda df, c: set(map(tuple, np.round(df[c].to_numpy(), 2)))  # noqa: E731
    ab = key(m_ab, ["xa", "ya", "xb", "yb"])
    ba = key(m_ba, ["xb", "yb", "xa", "ya"])
    assert len(ab & ba) > 0.8 * min(len(ab), len(ba))


def test_pooling_and_dedup():
    a, b = _pair()
    conf = mt.match_conf("sift")
    single, _ = mt.match_images(a, b, conf)
    pooled, info = mt.match_pooled([a, a], [b, b], [conf, conf])
    assert len(info["parts"]) == 4
    assert len(pooled) == len(mt.dedup(single, 1.5))  # identical parts collapse
    ms, _ = mt.match_images(a, b, mt.match_conf("sift", resolutions=(None, 200)))
    assert len(ms) >= len(single)
    assert len(mt.dedup(mt.empty_matches(), 1.5)) == 0


def test_featureless_images_give_empty_matches():
    flat = np.full((120, 160, 3), 90, np.uint8)
    m, info = mt.match_images(flat, flat, mt.match_conf("sift"))
    MATCHES.validate(m)
    assert len(m) == 0 and info["n_matches"] == 0


def test_bad_input():
    with pytest.raises(ValueError):
        mt.match_images(np.zeros((4, 4), np.uint8), np.zeros((100, 100), np.uint8), mt.CONFS["sift"])
    with pytest.raises(ValueError):
        mt.match_pooled([], [], [mt.CONFS["sift"]])


def test_draw_matches():
    a, b = _pair()
    m, _ = mt.match_images(a, b, mt.CONFS["sift"])
    img = mt.draw_matches(a, b, m, height=200)
    assert img.shape[0] == 200 and img.shape[2] == 3 and img.shape[1] == 2 * round(320 * 200 / 240)


def test_main_and_confs_from_dict(tmp_path):
    from webcam3d import io

    a, b = _pair()
    cv2.imwrite(str(tmp_path / "a.png"), a)
    cv2.imwrite(str(tmp_path / "b.png"), b)
    confs = mt.confs_from_dict({"presets": ["sift", "sift-plus"], "resolutions": [None], "sift": {"ratio": 0.7}})
    assert [c.sift.ratio for c in confs] == [0.7, 0.7] and confs[1].sift.root_sift
    out = mt.main({"presets": ["sift"]}, tmp_path / "a.png", tmp_path / "b.png", tmp_path / "m.parquet", tmp_path / "m.json",
                  extra_pairs=[(a, b)])
    m = io.read_table(out, MATCHES)
    info = io.read_json(tmp_path / "m.json")
    assert info["n_matches"] == len(m) > 50 and info["n_frame_pairs"] == 2 and info["size_a"] == [320, 240]


def test_sift_mutual_preset_is_one_to_one_and_precise():
    """The workflow's SIFT default (RootSIFT, ratio 0.8, mutual nearest neighbours): every
    keypoint of either image is used at most once, and the matches are at least as precise
    as the plain baseline's."""
    a, b = _pair()
    m, _ = mt.match_images(a, b, mt.CONFS["sift-mutual"])
    base, _ = mt.match_images(a, b, mt.CONFS["sift"])
    assert mt.CONFS["sift-mutual"].sift.mutual and len(m) > 50
    for cols in (["xa", "ya"], ["xb", "yb"]):
        assert not m.duplicated(subset=cols).any()
    assert np.mean(_h_error(m) < 1.5) >= np.mean(_h_error(base) < 1.5) - 0.01


# ---------------------------------------------------------------- working-resolution cap
def test_working_long_side_caps_every_scale():
    c = mt.MatchConf(resolutions=(None, 1024, 4000), max_long_side=1920)
    assert [c.working_long_side(r) for r in c.resolutions] == [1920, 1024, 1920]
    assert mt.MatchConf(resolutions=(None,), max_long_side=None).working_long_side(None) is None
    assert mt.CONFS["aliked+lightglue"].max_long_side == 1920
    with pytest.raises(ValueError, match="max_long_side"):
        mt.MatchConf(max_long_side=10)


@pytest.mark.parametrize("preset", ["sift-mutual", "aliked+lightglue"])
def test_cap_is_a_no_op_for_images_within_it(preset):
    """An image whose long side is within the cap is matched as it is: the same matches,
    bit for bit, as without a cap (and scale 1 recorded)."""
    a, b = _pair()
    runs = [mt.match_images(a, b, mt.match_conf(preset, resolutions=(None,), max_long_side=cap)) for cap in (None, 320, 1920)]
    for m, info in runs[1:]:
        pd.testing.assert_frame_equal(m, runs[0][0], check_exact=True)
        assert info["scales_a"] == info["scales_b"] == [1.0]
    assert runs[2][1]["max_long_side"] == 1920 and len(runs[0][0]) > 50


@pytest.mark.parametrize("preset", ["sift-mutual", "aliked+lightglue"])
def test_cap_downscales_large_images_and_keeps_full_resolution_coordinates(preset):
    """A 2560 x 1920 pair matched under a 640 px cap: the working images are 640 x 480
    (scale 0.25, recorded), the matches are in the original pixels (they fit the true
    full-resolution homography and span the whole 2560 px image)."""
    s = 8.0
    small = _texture()
    a = cv2.resize(small, (320 * 8, 240 * 8), interpolation=cv2.INTER_CUBIC)
    S = np.diag([s, s, 1.0])
    h_full = S @ H_AB @ np.linalg.inv(S)  # OpenCV pixel centres: the scale is about (0, 0) to first order
    b = cv2.warpPerspective(a, h_full, (a.shape[1], a.shape[0]), flags=cv2.INTER_LINEAR, borderValue=(128, 128, 128))
    m, info = mt.match_images(a, b, mt.match_conf(preset, resolutions=(None,), max_long_side=640))
    assert info["scales_a"] == info["scales_b"] == [0.25] and len(m) > 50
    xa, xb = mt.matches_array(m)
    pa = cv2.perspectiveTransform((xa - 0.5).reshape(-1, 1, 2), h_full).reshape(-1, 2) + 0.5
    err = np.linalg.norm(pa - xb, axis=1)
    assert np.median(err) < 4 * 1.5 and np.mean(err < 4 * 3) > 0.8  # working-resolution accuracy times 1 / scale
    assert xa[:, 0].max() > 1800 and xa[:, 1].max() > 1300  # original pixels, not the 640 px working image
