"""Workflow configuration: schema validation with one-line errors, defaults from the schema,
dataset resolution (synthetic twins and user datasets) and per-camera stage settings.

Used by the Snakefile at parse time, so it must stay light (no torch, no video decoding
beyond opening user videos once to check them)."""

from __future__ import annotations

import copy
import re
from pathlib import Path
from typing import Any

import jsonschema
import yaml

CAMERA_NAME = re.compile(r"^[A-Za-z0-9-]+$")
DATASET_NAME = re.compile(r"^[A-Za-z0-9_-]+$")


class ConfigError(ValueError):
    """A configuration problem, phrased as one line naming the dataset and the key."""


def _path_of(error: jsonschema.ValidationError) -> str:
    return ".".join(str(p) for p in error.absolute_path) or "<top level>"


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
    Raises ConfigError with one line naming the offending key (the most specific error)."""
    cfg = copy.deepcopy(config)
    cls = jsonschema.validators.validator_for(schema)
    errors = list(cls(schema).iter_errors(cfg))
    if errors:
        best = jsonschema.exceptions.best_match(errors, key=lambda e: (-len(e.absolute_path),) + jsonschema.exceptions.relevance(e))
        raise ConfigError(_one_line(best))
    _with_defaults(cls)(schema).validate(cfg)
    return cfg


def deep_merge(base: dict, override: dict | None) -> dict:
    out = copy.deepcopy(base)
    for k, v in (override or {}).items():
        out[k] = deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
    return out


def resolve_datasets(config: dict, check_files: bool = True) -> dict[str, dict]:
    """Return {dataset: resolved entry} with `cameras` filled for twins and paths checked.

    A resolved entry has: cameras {cam: {video|tracks, fps?, width?, height?, ...}},
    control_points (path or None), ground_truth (path or None), twin (name or None),
    pairs (list of "a__b"), reference (camera name)."""
    twins_dir = Path(config.get("twins_dir", "results/twins"))
    out: dict[str, dict] = {}
    for ds, entry in (config.get("datasets") or {}).items():
        if not DATASET_NAME.match(ds):
            raise ConfigError(f"datasets.{ds}: invalid dataset name (must match {DATASET_NAME.pattern})")
        entry = copy.deepcopy(entry)
        if entry.get("twin"):
            from webcam3d import synth  # local import: only the twin presets, no rendering

            twin = entry["twin"]
            if twin not in synth.TWINS:
                raise ConfigError(f"datasets.{ds}.twin: unknown twin {twin!r} (known: {', '.join(synth.TWINS)})")
            tdir = twins_dir / ds
            cams = {c: {"video": str(tdir / f"{c}.mp4")} | entry.get("cameras", {}).get(c, {}) for c in synth.twin_cameras(twin)}
            entry["cameras"] = cams
            entry.setdefault("control_points", str(tdir / "control_points.csv"))
            entry.setdefault("ground_truth", str(tdir / "ground_truth"))
            entry["twin_dir"] = str(tdir)
        else:
            entry["twin"] = None
            cams = entry.get("cameras") or {}
            if len(cams) < 2:
                raise ConfigError(f"datasets.{ds}.cameras: needs at least two cameras, got {len(cams)}")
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
                if check_files:
                    _check_camera_files(key, c)
            for k in ("control_points", "ground_truth"):
                if check_files and entry.get(k) and not Path(entry[k]).exists():
                    raise ConfigError(f"datasets.{ds}.{k}: {entry[k]} does not exist")
            entry.setdefault("control_points", None)
            entry.setdefault("ground_truth", None)
        names = sorted(entry["cameras"])
        entry["reference"] = entry.get("reference") or names[0]
        if entry["reference"] not in names:
            raise ConfigError(f"datasets.{ds}.reference: {entry['reference']!r} is not one of its cameras {names}")
        entry["pairs"] = _pairs(ds, names, entry.get("pairs"))
        out[ds] = entry
    return out


def _check_camera_files(key: str, cam: dict) -> None:
    from webcam3d.io import InputError, video_info

    if cam.get("video"):
        try:
            video_info(cam["video"])
        except InputError as exc:
            raise ConfigError(f"{key}.video: {exc}") from None
    else:
        path = Path(cam["tracks"])
        if not path.is_file():
            raise ConfigError(f"{key}.tracks: {path} does not exist")
        try:
            path.open("rb").close()
        except OSError as exc:
            raise ConfigError(f"{key}.tracks: {path} is not readable ({exc})") from None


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


def stage_conf(config: dict, datasets: dict, ds: str, cam: str | None, stage: str) -> dict[str, Any]:
    """Settings of `stage` for one camera (or dataset when cam is None): global defaults,
    overridden by `datasets.<ds>.<stage>`, overridden by `datasets.<ds>.cameras.<cam>.<stage>`."""
    conf = deep_merge(config.get(stage) or {}, datasets[ds].get(stage))
    if cam is not None:
        conf = deep_merge(conf, datasets[ds]["cameras"][cam].get(stage))
    return conf
