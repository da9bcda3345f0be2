from pathlib import Path

import dataclasses

import pytest
import yaml

from webcam3d import config as w3c
from webcam3d import synth

REPO = Path(__file__).resolve().parents[2]
SCHEMA = w3c.load_schema(REPO / "workflow/schemas/config.schema.yaml")
TWINS = {t: synth.twin_cameras(t) for t in synth.TWINS}  # what rules/common.smk passes


def _cfg(cams):
    return {"datasets": {"tiny": {"cameras": cams}}}


def test_defaults_filled_and_datasets_resolved(tiny_videos):
    cfg = w3c.validate(_cfg({"cam0": {"video": str(tiny_videos[0])}, "cam1": {"video": str(tiny_videos[1])}}), SCHEMA)
    assert cfg["frames"]["n_samples"] == 60 and cfg["seed"] == 0
    ds = w3c.resolve_datasets(cfg)
    assert ds["tiny"]["pairs"] == ["cam0__cam1"] and ds["tiny"]["reference"] == "cam0"


def default_config() -> dict:
    """config/config.yaml and config/datasets.yaml, validated (defaults filled)."""
    cfg = yaml.safe_load((REPO / "config/config.yaml").read_text()) | yaml.safe_load((REPO / "config/datasets.yaml").read_text())
    return w3c.validate(cfg, SCHEMA)


def test_default_config_files_validate():
    cfg = default_config()
    ds = w3c.resolve_datasets(cfg, twins=TWINS)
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


def test_pairs_restriction_and_stage_conf(tiny_videos, tmp_path):
    from tests.conftest import write_moving_square_video

    third = write_moving_square_video(tmp_path / "cam2.mp4", shift=10)
    cams = {c: {"video": str(v)} for c, v in zip(("a", "b", "c"), [*tiny_videos, third])}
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


def test_twins_are_described_by_the_caller():
    cfg = w3c.validate({"datasets": {"mini": {"twin": "branhot"}}}, SCHEMA)
    ds = w3c.resolve_datasets(cfg, twins={"branhot": ["cam0", "cam1"]})
    assert sorted(ds["mini"]["cameras"]) == ["cam0", "cam1"] and ds["mini"]["twin_dir"] == "results/twins/mini"
    with pytest.raises(w3c.ConfigError, match="datasets.mini.twin: unknown twin 'branhot'"):
        w3c.resolve_datasets(cfg)


# ---------------------------------------------------------------- presets per kind of scene
def _scene_config(tiny_videos, ds_tracking=None, cam_tracking=None, scenes=None):
    cams = {"cam0": {"video": str(tiny_videos[0])}, "cam1": {"video": str(tiny_videos[1])}}
    if cam_tracking is not None:
        cams["cam1"]["tracking"] = cam_tracking
    entry = {"cameras": cams} | ({"tracking": ds_tracking} if ds_tracking is not None else {})
    raw = {"tracking": {"preset": "mog2", "history": 500},
           "scenes": {"tracking": scenes or {"ships": {"background": "video", "history": 5000, "centre": "box"}}},
           "datasets": {"tiny": entry}}
    cfg = w3c.validate(raw, SCHEMA)
    return cfg, w3c.resolve_datasets(cfg)


def test_scene_preset_takes_the_place_of_its_key_and_own_keys_win(tiny_videos):
    cfg, ds = _scene_config(tiny_videos, ds_tracking={"segment_every": 2, "scene": "ships", "centre": "moments"})
    conf = w3c.stage_conf(cfg, ds, "tiny", "cam0", "tracking")
    assert list(conf.items()) == [("preset", "mog2"), ("history", 5000), ("segment_every", 2),
                                  ("background", "video"), ("centre", "moments")]
    assert ds["tiny"]["tracking"] == {"segment_every": 2, "background": "video", "history": 5000, "centre": "moments"}


def test_scene_preset_per_camera(tiny_videos):
    cfg, ds = _scene_config(tiny_videos, cam_tracking={"scene": "ships", "gate_px": 60})
    assert w3c.stage_conf(cfg, ds, "tiny", "cam0", "tracking") == {"preset": "mog2", "history": 500}
    assert w3c.stage_conf(cfg, ds, "tiny", "cam1", "tracking") == {
        "preset": "mog2", "history": 5000, "background": "video", "centre": "box", "gate_px": 60}
    w3c.check_scenes(cfg, ds, ["tracking"])


def test_unknown_or_nested_scene_gives_one_line(tiny_videos):
    with pytest.raises(w3c.ConfigError, match=r"datasets.tiny.cameras.cam1.tracking.scene: unknown preset 'boats' \(known: ships\)"):
        _scene_config(tiny_videos, cam_tracking={"scene": "boats"})
    cfg, ds = _scene_config(tiny_videos)
    cfg["tracking"]["scene"] = "boats"
    with pytest.raises(w3c.ConfigError, match="^tracking.scene: unknown preset 'boats'"):
        w3c.check_scenes(cfg, ds, ["tracking"])
    cfg, ds = _scene_config(tiny_videos, scenes={"ships": {"history": 5000}, "fast": {"scene": "ships"}})
    with pytest.raises(w3c.ConfigError, match="scenes.tracking.fast.scene: a preset cannot select another preset"):
        w3c.check_scenes(cfg, ds, ["tracking"])


def test_default_datasets_resolve_every_scene():
    cfg = default_config()
    ds = w3c.resolve_datasets(cfg, twins=TWINS)
    w3c.check_scenes(cfg, ds, ["tracking"])
    used = set()
    for name, entry in cfg["datasets"].items():
        for section in [entry.get("tracking") or {}, *((c.get("tracking") or {}) for c in (entry.get("cameras") or {}).values())]:
            used.add(section.get("scene"))
    assert used - {None} == set(cfg["scenes"]["tracking"]), "every preset is used, every used one defined"
    from webcam3d.tracking import make_conf

    for name, entry in ds.items():
        for cam in entry["cameras"]:
            conf = w3c.stage_conf(cfg, ds, name, cam, "tracking")
            assert "scene" not in conf
            make_conf(conf)  # a valid TrackerConf


# ---------------------------------------------------------------- configuration defined once
def _sections():
    """{config section: (its schema properties, dataclass, keys the workflow handles itself,
    dataclass fields the workflow fills in from elsewhere)}."""
    from webcam3d.calib.options import SingleViewConf, TwoViewConf
    from webcam3d.frames import FramesConf
    from webcam3d.recon.options import ReconOptions
    from webcam3d.sync import SyncConf
    from webcam3d.tracking import TrackerConf
    from webcam3d.verification import ReliabilityConf, VerifyConf

    props = SCHEMA["properties"]
    calib, verif = props["calibration"]["properties"], props["verification"]["properties"]
    return {
        # preset: a webcam3d.tracking.CONFS name; scene: a preset of scenes.tracking
        "tracking": (SCHEMA["definitions"]["tracking"]["properties"], TrackerConf, {"preset", "scene"}, set()),
        # the static F and the calibrations are inputs of the rule; the joint solve's thresholds go
        # to sync_dataset; seed is the global seed
        "sync": (props["sync"]["properties"], SyncConf,
                 {"static_F", "use_calibration", "use_two_view", "max_residual_frames", "cycle_tol_frames"}, {"seed"}),
        "calibration.two_view": (calib["two_view"]["properties"], TwoViewConf, set(), {"seed"}),
        "calibration.single": (calib["single"]["properties"], SingleViewConf, set(), {"seed"}),
        # variants and matchers choose the jobs and inputs; setting and estimator come from the variant
        "reconstruction": (props["reconstruction"]["properties"], ReconOptions, {"variants", "matchers"},
                           {"setting", "estimator", "optimise_sync", "seed"}),
        "frames": (props["frames"]["properties"], FramesConf, set(), set()),
        # estimator comes from the job's wildcard
        "verification": (verif, VerifyConf, {"use_calibration", "draw_max"}, {"estimator"}),
        "verification.reliability": (verif["reliability"]["properties"], ReliabilityConf, set(), set()),
    }


# config/config.yaml values that are the workflow's choice, not the library's default
WORKFLOW_CHOICES = {("tracking", "detect_every"): 2, ("tracking", "threads"): 2}


def _default(f: dataclasses.Field):
    value = f.default if f.default_factory is dataclasses.MISSING else f.default_factory()
    return list(value) if isinstance(value, tuple) else value


def _config_section(cfg: dict, section: str) -> dict:
    for key in section.split("."):
        cfg = cfg[key]
    return cfg


@pytest.mark.parametrize("section", list(_sections()))
def test_schema_keys_are_the_dataclass_fields(section):
    props, cls, workflow_keys, filled = _sections()[section]
    fields = {f.name for f in dataclasses.fields(cls)}
    assert set(props) - workflow_keys == fields - filled, (
        f"schema only: {sorted(set(props) - workflow_keys - fields)}, dataclass only: {sorted(fields - filled - set(props))}")


@pytest.mark.parametrize("section", list(_sections()))
def test_schema_and_config_defaults_are_the_dataclass_defaults(section):
    props, cls, _, _ = _sections()[section]
    config = _config_section(yaml.safe_load((REPO / "config/config.yaml").read_text()), section)
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(f.type) or f.name not in props or "properties" in props[f.name]:
            continue  # nested sections are compared on their own
        if "default" in props[f.name]:
            assert props[f.name]["default"] == _default(f), f"schema default of {section}.{f.name}"
        if f.name in config:
            expected = WORKFLOW_CHOICES.get((section, f.name), _default(f))
            assert config[f.name] == expected, f"config/config.yaml {section}.{f.name}"


def test_config_values_are_the_schema_defaults():
    """Where the schema gives a default, config/config.yaml (which always loads) says the same."""

    def walk(schema: dict, config: dict, where: str):
        for key, value in config.items():
            sub = (schema.get("properties") or {}).get(key)
            if sub is None or "$ref" in sub:
                continue
            if "default" in sub and not isinstance(value, dict):
                assert sub["default"] == value, f"{where}{key}"
            if isinstance(value, dict):
                for k, v in (sub.get("default") or {}).items():
                    assert value.get(k, v) == v, f"{where}{key}.{k}"
                walk(sub, value, f"{where}{key}.")

    walk(SCHEMA, yaml.safe_load((REPO / "config/config.yaml").read_text()), "")


# ---------------------------------------------------------------- checks before the first job
def test_config_file_syntax_error_names_file_and_line(tmp_path):
    """What check_config_files says of a file Snakemake has not read yet (Snakemake itself reads
    a --configfile first and names neither file nor line)."""
    p = tmp_path / "my.yaml"
    p.write_text("datasets:\n  bad:\n    cameras: {cam0: {video: [x}\n")
    with pytest.raises(w3c.ConfigError, match=rf"^{p} line 3, column \d+: .* \(YAML syntax\)$"):
        w3c.check_config_files([p])
    p.write_text("a: 1\nb:\n  c: 2\n  c: 3\n")
    with pytest.raises(w3c.ConfigError, match=rf"^{p} line 4: key 'c' given twice \(first on line 3\)"):
        w3c.check_config_files([p])
    w3c.check_config_files([REPO / "config/config.yaml", REPO / "config/datasets.yaml"])


def test_non_finite_numbers_are_found_in_lists_and_named():
    with pytest.raises(w3c.ConfigError, match=r"^matching.sift.resolutions.1: nan is not a finite number$"):
        w3c.validate({"matching": {"sift": {"resolutions": [None, float("nan")]}}}, SCHEMA)


def test_reserved_names_follow_twins_dir(tiny_videos):
    cams = {"cam0": {"video": str(tiny_videos[0])}, "cam1": {"video": str(tiny_videos[1])}}
    cfg = w3c.validate({"twins_dir": "results/generated", "datasets": {"generated": {"cameras": cams}}}, SCHEMA)
    with pytest.raises(w3c.ConfigError, match="datasets.generated: reserved name"):
        w3c.resolve_datasets(cfg)
    assert w3c.reserved_dataset_names("elsewhere/twins") == {"all_datasets", "twins"}


def test_one_line_per_problem_of_a_file(tiny_videos, tmp_path):
    t = tmp_path / "t.txt"
    t.write_text("frame x y\n1 inf 2\n2 5 nan\n")
    cams = {"cam0": {"video": str(tiny_videos[0])}, "cam1": {"tracks": str(t), "fps": 10, "width": 160, "height": 120}}
    with pytest.raises(w3c.ConfigError) as err:
        w3c.resolve_datasets(w3c.validate(_cfg(cams), SCHEMA))
    assert str(err.value).splitlines() == [f"datasets.tiny.cameras.cam1.tracks: {t} line 2: x is inf (not a finite number)",
                                           f"datasets.tiny.cameras.cam1.tracks: {t} line 3: y is nan (not a finite number)"]
    assert w3c.exit_message(err.value).splitlines()[1].startswith("webcam3d: configuration error: datasets.tiny")
