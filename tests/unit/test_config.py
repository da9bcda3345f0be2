from pathlib import Path

import pytest

from webcam3d import config as w3c

REPO = Path(__file__).resolve().parents[2]
SCHEMA = w3c.load_schema(REPO / "workflow/schemas/config.schema.yaml")


def _cfg(cams):
    return {"datasets": {"tiny": {"cameras": cams}}}


def test_defaults_filled_and_datasets_resolved(tiny_videos):
    cfg = w3c.validate(_cfg({"cam0": {"video": str(tiny_videos[0])}, "cam1": {"video": str(tiny_videos[1])}}), SCHEMA)
    assert cfg["frames"]["n_samples"] == 60 and cfg["seed"] == 0
    ds = w3c.resolve_datasets(cfg)
    assert ds["tiny"]["pairs"] == ["cam0__cam1"] and ds["tiny"]["reference"] == "cam0"


def test_default_config_files_validate():
    import yaml

    cfg = yaml.safe_load((REPO / "config/config.yaml").read_text()) | yaml.safe_load((REPO / "config/datasets.yaml").read_text())
    cfg = w3c.validate(cfg, SCHEMA)
    ds = w3c.resolve_datasets(cfg)
    assert sorted(ds) == sorted("croatia newyork timesq aalshav branhot branpor rottpor texair lauwhav".split())


@pytest.mark.parametrize(
    "cams, message",
    [
        ({"cam0": {"vidoe": "x.mp4"}, "cam1": {"video": "y.mp4"}}, "unknown key datasets.tiny.cameras.cam0.vidoe"),
        ({"cam0": {"video": "/nonexistent.mp4"}, "cam1": {"video": "/nonexistent.mp4"}}, "datasets.tiny.cameras.cam0.video: /nonexistent.mp4: video file does not exist"),
        ({"cam_0": {"video": "x.mp4"}, "cam1": {"video": "y.mp4"}}, "cam_0"),
        ({"cam0": {"video": "x.mp4", "fps": "fast"}, "cam1": {"video": "y.mp4"}}, "datasets.tiny.cameras.cam0.fps"),
        ({"cam0": {"tracks": "t.csv"}, "cam1": {"video": "y.mp4"}}, "datasets.tiny.cameras.cam0.width: required"),
        ({"cam0": {"video": "x.mp4"}}, "needs at least two cameras"),
    ],
)
def test_bad_config_gives_one_line(cams, message):
    with pytest.raises(w3c.ConfigError) as err:
        w3c.resolve_datasets(w3c.validate(_cfg(cams), SCHEMA))
    assert message in str(err.value) and "\n" not in str(err.value)


def test_unreadable_video(tmp_path):
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"not a video")
    with pytest.raises(w3c.ConfigError, match="cannot open video"):
        w3c.resolve_datasets(w3c.validate(_cfg({"a": {"video": str(bad)}, "b": {"video": str(bad)}}), SCHEMA))


def test_pairs_restriction_and_stage_conf(tiny_videos):
    cams = {c: {"video": str(v)} for c, v in zip(("a", "b", "c"), tiny_videos + tiny_videos[:1])}
    cams["b"]["tracking"] = {"method": "csrt"}
    raw = {"datasets": {"tiny": {"cameras": cams, "pairs": ["b__a"]}}}
    cfg = w3c.validate(raw, SCHEMA)
    ds = w3c.resolve_datasets(cfg)
    assert ds["tiny"]["pairs"] == ["a__b"]
    cfg["tracking"] = {"method": "mog2", "min_len": 5}
    assert w3c.stage_conf(cfg, ds, "tiny", "b", "tracking") == {"method": "csrt", "min_len": 5}
    assert w3c.stage_conf(cfg, ds, "tiny", "a", "tracking") == {"method": "mog2", "min_len": 5}
    with pytest.raises(w3c.ConfigError, match="is not a pair"):
        w3c.resolve_datasets(w3c.validate({"datasets": {"tiny": {"cameras": cams, "pairs": ["a__z"]}}}, SCHEMA))


def test_pair_id_is_sorted():
    assert w3c.pair_id("cam1", "cam0") == "cam0__cam1" == w3c.pair_id("cam0", "cam1")
    assert w3c.split_pair("cam0__cam1") == ("cam0", "cam1")
