"""Workflow configuration: schema validation with one-line errors, defaults from the schema,
dataset resolution (synthetic twins, described by the caller, and user datasets) and
per-camera stage settings with named presets per kind of scene.

Used by the Snakefile at parse time, so it must stay light (no torch, no video decoding
beyond opening user videos once to check them)."""

from __future__ import annotations

import contextlib
import copy
import math
import os
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import jsonschema
import yaml

CAMERA_NAME = re.compile(r"^[A-Za-z0-9-]+$")
DATASET_NAME = re.compile(r"^[A-Za-z0-9_-]+$")
# folders directly under results/ that the workflow writes itself (rules/*.smk): a dataset of
# that name would share them; the folder of `twins_dir` under results/ is reserved too
RESERVED_DATASET_NAMES = ("all_datasets", "twins")
# (smaller, larger): settings that bound a range, the first at most the second
ORDERED_KEYS = (
    ("calibration.two_view.lam_min", "calibration.two_view.lam_max"),
    ("calibration.single.lam_min", "calibration.single.lam_max"),
    ("calibration.single.f_min_scaled", "calibration.single.f_max_scaled"),
)


class ConfigError(ValueError):
    """A configuration problem, phrased as one line naming the dataset and the key."""


def _path_of(error: jsonschema.ValidationError) -> str:
    return ".".join(str(p) for p in error.absolute_path) or "<top level>"


_USERINFO = re.compile(r"(://)[^/@\s]*@")  # user:password in a URL, hidden in messages (they reach logs)


def _one_line(error: jsonschema.ValidationError) -> str:
    where = _path_of(error)
    if error.validator == "additionalProperties":
        extra = sorted(set(error.instance) - set(error.schema.get("properties", {})))
        if error.schema.get("patternProperties") or error.schema.get("propertyNames"):
            return f"{where}: invalid name(s) {extra}"
        keys = ", ".join(f"{where}.{k}" if where != "<top level>" else k for k in extra)
        allowed = ", ".join(sorted(error.schema.get("properties", {})))
        return f"unknown key {keys} (allowed here: {allowed})"
    if error.validator == "propertyNames":
        return f"{where}: invalid name {error.instance!r} (must match {error.schema.get('pattern')})"
    if error.validator == "required":
        return f"{where}: {error.message}"
    if error.validator == "oneOf" and where.startswith("datasets."):
        return f"{where}: a dataset needs either `twin:` (a synthetic twin) or `cameras:` (videos or tracks)"
    if error.validator in ("type", "enum", "minimum", "maximum", "exclusiveMinimum", "minProperties", "pattern"):
        return f"{where}: {error.message}"
    return f"{where}: {error.message}"


def _with_defaults(validator_class):
    validate_properties = validator_class.VALIDATORS["properties"]

    def set_defaults(validator, properties, instance, schema):
        if isinstance(instance, dict):
            for prop, sub in properties.items():
                if "default" in sub and prop not in instance:
                    instance[prop] = copy.deepcopy(sub["default"])
        yield from validate_properties(validator, properties, instance, schema)

    return jsonschema.validators.extend(validator_class, {"properties": set_defaults})


def load_schema(path: str | Path) -> dict:
    return yaml.safe_load(Path(path).read_text())


def validate(config: dict, schema: dict) -> dict:
    """Validate `config` against `schema`, fill defaults, return a new dict.
    Raises ConfigError with one line naming the offending key: a number that is not finite
    (`.inf`, `.nan`), else the most specific schema error, else a range given upside down."""
    cfg = copy.deepcopy(config)
    bad = _non_finite(cfg, "")
    if bad:
        raise ConfigError(f"{bad[0]}: {bad[1]} is not a finite number")
    cls = jsonschema.validators.validator_for(schema)
    errors = list(cls(schema).iter_errors(cfg))
    if errors:
        best = jsonschema.exceptions.best_match(errors, key=lambda e: (-len(e.absolute_path),) + jsonschema.exceptions.relevance(e))
        raise ConfigError(_USERINFO.sub(r"\1***@", _one_line(best)))
    _with_defaults(cls)(schema).validate(cfg)
    for lo, hi in ORDERED_KEYS:
        a, b = _get(cfg, lo), _get(cfg, hi)
        if a is not None and b is not None and a > b:
            raise ConfigError(f"{lo}: {a} is above {hi} ({b})")
    return cfg


def _non_finite(obj: Any, where: str) -> tuple[str, float] | None:
    """(dotted key, value) of the first float in `obj` that is inf or nan, else None."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return where or "<top level>", obj
    items = obj.items() if isinstance(obj, dict) else enumerate(obj) if isinstance(obj, list) else ()
    for k, v in items:
        found = _non_finite(v, f"{where}.{k}" if where else str(k))
        if found:
            return found
    return None


def _get(cfg: dict, dotted: str) -> Any:
    for k in dotted.split("."):
        cfg = cfg.get(k) if isinstance(cfg, dict) else None
    return cfg


def prepare(config: dict, schema: dict, *, twins: Mapping[str, Sequence[str]], stages: Sequence[str],
            files: Iterable[str | Path] = ()) -> tuple[dict, dict[str, dict]]:
    """Everything the workflow checks before its first job: the config files as written
    (`files`, check_config_files), the merged `config` (validate), the datasets with every
    input file (resolve_datasets) and the presets (check_scenes). Returns (validated config,
    datasets); ConfigError otherwise."""
    check_config_files(files)
    cfg = validate(config, schema)
    datasets = resolve_datasets(cfg, twins=twins)
    check_scenes(cfg, datasets, stages)
    return cfg, datasets


def exit_message(exc: ConfigError) -> str:
    """The lines the workflow stops with: one per problem, each naming what is wrong."""
    return "\n".join(f"webcam3d: configuration error: {line}" for line in str(exc).splitlines())


class _StrictLoader(yaml.SafeLoader):
    """YAML loader that refuses a key given twice in one mapping (YAML keeps the last one)."""

    def construct_mapping(self, node, deep=False):
        seen: dict = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            line = key_node.start_mark.line + 1
            try:
                if key in seen:
                    raise ConfigError(f"{key_node.start_mark.name} line {line}: key {key!r} given twice (first on line "
                                      f"{seen[key]}); the second would silently replace the first")
            except TypeError:  # an unhashable key: the ordinary constructor reports it
                break
            seen[key] = line
        return super().construct_mapping(node, deep)


def check_config_files(paths: Iterable[str | Path]) -> None:
    """Each YAML/JSON config file parses with no key given twice in a mapping; ConfigError
    naming the file and line otherwise."""
    for path in paths:
        try:
            with open(path, encoding="utf-8") as fh:
                yaml.load(fh, Loader=_StrictLoader)  # noqa: S506 - a SafeLoader subclass
        except OSError as exc:
            raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None
        except yaml.MarkedYAMLError as exc:
            mark = exc.problem_mark or exc.context_mark
            where = f" line {mark.line + 1}, column {mark.column + 1}" if mark else ""
            raise ConfigError(f"{path}{where}: {exc.problem or exc.context} (YAML syntax)") from None
        except yaml.YAMLError as exc:
            raise ConfigError(f"{path}: {str(exc).splitlines()[0]} (YAML syntax)") from None


def deep_merge(base: dict, override: dict | None) -> dict:
    out = copy.deepcopy(base)
    for k, v in (override or {}).items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def resolve_datasets(config: dict, check_files: bool = True, *, twins: Mapping[str, Sequence[str]] | None = None) -> dict[str, dict]:
    """Return {dataset: resolved entry} with `cameras` filled for twins and paths checked.

    twins: {twin name: its camera names}, the synthetic twins a dataset may name with `twin:`
    (the workflow passes them; this module does not know the generator).
    check_files: open every file of the user's datasets (videos probed, tracks, control
    points and ground truth read and checked row by row).
    A resolved entry has: cameras {cam: {video|tracks, fps?, width?, height?, ...}},
    control_points (path or None), ground_truth (path or None), twin (name or None),
    pairs (list of "a__b"), reference (camera name). Stage sections of the dataset and its
    cameras that select a preset (`scene:`) hold the preset's settings instead."""
    twins_dir = Path(config.get("twins_dir", "results/twins"))
    reserved = reserved_dataset_names(twins_dir)
    min_frames = int((config.get("frames") or {}).get("min_frames", 10))
    out: dict[str, dict] = {}
    for ds, entry in (config.get("datasets") or {}).items():
        if not DATASET_NAME.match(ds):
            raise ConfigError(f"datasets.{ds}: invalid dataset name (must match {DATASET_NAME.pattern})")
        if ds in reserved:
            raise ConfigError(f"datasets.{ds}: reserved name (the workflow writes results/{ds} itself); "
                              "choose another dataset name")
        entry = copy.deepcopy(entry)
        if entry.get("twin"):
            _resolve_twin(ds, entry, twins or {}, twins_dir)
        else:
            _resolve_user_dataset(ds, entry, check_files, min_frames)
        _expand_entry_scenes(ds, entry, config.get("scenes") or {})
        names = sorted(entry["cameras"])
        entry["reference"] = entry.get("reference") or names[0]
        if entry["reference"] not in names:
            raise ConfigError(f"datasets.{ds}.reference: {entry['reference']!r} is not one of its cameras {names}")
        entry["pairs"] = _pairs(ds, names, entry.get("pairs"))
        out[ds] = entry
    return out


def reserved_dataset_names(twins_dir: str | Path = "results/twins") -> set[str]:
    """Names a dataset may not have: the workflow's own folders directly under results/."""
    parts = Path(twins_dir).parts
    return set(RESERVED_DATASET_NAMES) | ({parts[1]} if len(parts) > 1 and parts[0] == "results" else set())


def _resolve_twin(ds: str, entry: dict, twins: Mapping[str, Sequence[str]], twins_dir: Path) -> None:
    """Fill a twin dataset's cameras (videos the twin's rule generates) and files, in place."""
    twin = entry["twin"]
    if twin not in twins:
        raise ConfigError(f"datasets.{ds}.twin: unknown twin {twin!r} (known: {', '.join(twins) or 'none given'})")
    tdir = twins_dir / ds
    cams = {c: {"video": str(tdir / f"{c}.mp4")} | entry.get("cameras", {}).get(c, {}) for c in twins[twin]}
    entry["cameras"] = cams
    entry.setdefault("control_points", str(tdir / "control_points.csv"))
    entry.setdefault("ground_truth", str(tdir / "ground_truth"))
    entry["twin_dir"] = str(tdir)


def _resolve_user_dataset(ds: str, entry: dict, check_files: bool, min_frames: int) -> None:
    """Check a dataset of the user's videos or tracks (names, sources, files), in place."""
    entry["twin"] = None
    cams = entry.get("cameras") or {}
    if len(cams) < 2:
        raise ConfigError(f"datasets.{ds}.cameras: needs at least two cameras, got {len(cams)}")
    sizes: dict[str, tuple[int, int] | None] = {}
    sources: dict[str, str] = {}
    for cam, c in cams.items():
        if not CAMERA_NAME.match(cam):
            raise ConfigError(f"datasets.{ds}.cameras.{cam}: invalid camera name (must match {CAMERA_NAME.pattern})")
        key = f"datasets.{ds}.cameras.{cam}"
        if bool(c.get("video")) == bool(c.get("tracks")):
            raise ConfigError(f"{key}: give exactly one of `video:` or `tracks:`")
        if c.get("tracks"):
            for k in ("width", "height", "fps"):
                if k not in c:
                    raise ConfigError(f"{key}.{k}: required when the camera supplies `tracks:`")
        kind = "video" if c.get("video") else "tracks"
        same = os.path.realpath(c[kind])
        if same in sources:
            raise ConfigError(f"{key}.{kind}: {c[kind]} is also the input of camera {sources[same]} "
                              "(each camera needs its own video or tracks)")
        sources[same] = cam
        with _quiet_ffmpeg():
            sizes[cam] = _check_camera_files(key, c, min_frames) if check_files else None
    if check_files:
        _check_dataset_files(ds, entry, sizes)
    entry.setdefault("control_points", None)
    entry.setdefault("ground_truth", None)


def _expand_entry_scenes(ds: str, entry: dict, scenes: Mapping[str, dict]) -> None:
    """Replace, in place, the `scene:` of the dataset's and its cameras' stage sections by the
    preset's settings (expand_scene)."""
    for stage, presets in scenes.items():
        if stage in entry:
            entry[stage] = expand_scene(entry[stage], presets or {}, f"datasets.{ds}.{stage}")
        for cam, c in entry["cameras"].items():
            if stage in c:
                c[stage] = expand_scene(c[stage], presets or {}, f"datasets.{ds}.cameras.{cam}.{stage}")


def _check_camera_files(key: str, cam: dict, min_frames: int) -> tuple[int, int]:
    """Probe the camera's video (frames, frame rate) or read its tracks; its image size."""
    from webcam3d.io import InputError, read_supplied_tracks, video_info

    if cam.get("tracks"):
        try:
            read_supplied_tracks(cam["tracks"], cam["width"], cam["height"])
        except InputError as exc:
            raise ConfigError(_prefixed(f"{key}.tracks", exc)) from None
        return int(cam["width"]), int(cam["height"])
    try:
        info = video_info(cam["video"])
    except InputError as exc:
        raise ConfigError(f"{key}.video: {exc}") from None
    fps = cam.get("fps") or info["fps"]
    if not (math.isfinite(fps) and fps > 0):
        raise ConfigError(f"{key}.video: {cam['video']}: frame rate unknown (the container gives {info['fps']:g}); "
                          "give `fps:` for this camera")
    if info["frames"] < min_frames:
        raise ConfigError(f"{key}.video: {cam['video']}: only {info['frames']} frames, at least {min_frames} "
                          "needed (frames.min_frames)")
    return int(cam.get("width") or info["width"]), int(cam.get("height") or info["height"])


@contextlib.contextmanager
def _quiet_ffmpeg():
    """Keep FFmpeg's own log lines (e.g. "moov atom not found") off the console while videos are
    probed: OpenCV reads OPENCV_FFMPEG_LOGLEVEL once, when it first opens a video in the
    process; the variable is removed afterwards, so jobs (child processes) log as usual."""
    if "OPENCV_FFMPEG_LOGLEVEL" in os.environ:
        yield
        return
    os.environ["OPENCV_FFMPEG_LOGLEVEL"] = "-8"  # AV_LOG_QUIET
    try:
        yield
    finally:
        os.environ.pop("OPENCV_FFMPEG_LOGLEVEL", None)


def _check_dataset_files(ds: str, entry: dict, sizes: dict[str, tuple[int, int] | None]) -> None:
    """The dataset's control points (cameras of the dataset, in their images) and ground truth."""
    from webcam3d.io import InputError, read_control_points
    from webcam3d.supplied import check_ground_truth

    try:
        if entry.get("control_points"):
            read_control_points(entry["control_points"], sizes)
    except InputError as exc:
        raise ConfigError(_prefixed(f"datasets.{ds}.control_points", exc)) from None
    try:
        if entry.get("ground_truth"):
            check_ground_truth(entry["ground_truth"], list(sizes))
    except InputError as exc:
        raise ConfigError(_prefixed(f"datasets.{ds}.ground_truth", exc)) from None


def _prefixed(key: str, exc: Exception) -> str:
    """Every line of a (possibly multi-line) message, prefixed with the config key."""
    return "\n".join(f"{key}: {line}" for line in str(exc).splitlines())


def _pairs(ds: str, names: list[str], wanted: list[str] | None) -> list[str]:
    allp = [f"{a}__{b}" for i, a in enumerate(names) for b in names[i + 1 :]]
    if not wanted:
        return allp
    out = []
    for p in wanted:
        a, _, b = p.partition("__")
        key = pair_id(a, b) if a in names and b in names and a != b else None
        if key is None:
            raise ConfigError(f"datasets.{ds}.pairs: {p!r} is not a pair of its cameras {names} (write a__b)")
        out.append(key)
    return sorted(set(out))


def pair_id(a: str, b: str) -> str:
    """The single place pair keys are made: `{a}__{b}` with a < b."""
    a, b = sorted((a, b))
    return f"{a}__{b}"


def split_pair(pair: str) -> tuple[str, str]:
    a, _, b = pair.partition("__")
    return a, b


def expand_scene(section: dict | None, presets: Mapping[str, dict], where: str) -> dict | None:
    """`section` (one level of a stage's settings) with its `scene: <name>` key replaced, at
    its place, by the settings of preset `presets[name]` that the section does not set itself
    (the section's own keys win). Without `scene`, `section` itself."""
    if not section or "scene" not in section:
        return section
    name = section["scene"]
    if name not in presets:
        raise ConfigError(f"{where}.scene: unknown preset {name!r} (known: {', '.join(presets) or 'none'})")
    out: dict[str, Any] = {}
    for k, v in section.items():
        if k == "scene":
            out.update({pk: copy.deepcopy(pv) for pk, pv in presets[name].items() if pk not in section})
        else:
            out[k] = v
    return out


def _presets(config: dict, stage: str) -> dict[str, dict]:
    return (config.get("scenes") or {}).get(stage) or {}


def check_scenes(config: dict, datasets: dict, stages: Sequence[str]) -> None:
    """Every `scene:` of the global, dataset and camera sections of `stages` names a preset of
    `scenes.<stage>`, and no preset selects another one; ConfigError otherwise."""
    for stage, presets in (config.get("scenes") or {}).items():
        for name, preset in (presets or {}).items():
            if "scene" in (preset or {}):
                raise ConfigError(f"scenes.{stage}.{name}.scene: a preset cannot select another preset")
    for stage in stages:
        for ds, entry in datasets.items():
            for cam in entry["cameras"]:
                stage_conf(config, datasets, ds, cam, stage)


def stage_conf(config: dict, datasets: dict, ds: str, cam: str | None, stage: str) -> dict[str, Any]:
    """Settings of `stage` for one camera (or dataset when cam is None): global defaults,
    overridden by `datasets.<ds>.<stage>`, overridden by `datasets.<ds>.cameras.<cam>.<stage>`.
    Each level may select a preset of `scenes.<stage>` with `scene: <name>` (expand_scene)."""
    presets = _presets(config, stage)
    conf = deep_merge(
        expand_scene(config.get(stage), presets, stage) or {},
        expand_scene(datasets[ds].get(stage), presets, f"datasets.{ds}.{stage}"),
    )
    if cam is not None:
        section = datasets[ds]["cameras"][cam].get(stage)
        conf = deep_merge(conf, expand_scene(section, presets, f"datasets.{ds}.cameras.{cam}.{stage}"))
    return conf
