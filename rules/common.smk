# Input functions, wildcard constraints and the validated configuration.
# Real logic (validation, dataset resolution, per-camera settings) is in webcam3d.config.
import sys
from pathlib import Path

sys.path.insert(0, str(Path(workflow.basedir) / "src"))

from webcam3d import config as w3c
from webcam3d.provenance import code_version
from webcam3d.cache import check_writable, setup_output_cache

try:
    config = w3c.validate(
        config,
        w3c.load_schema(Path(workflow.basedir) / "workflow/schemas/config.schema.yaml"),
    )
    DATASETS = w3c.resolve_datasets(config)
except w3c.ConfigError as exc:
    sys.exit(f"webcam3d: configuration error: {exc}")

try:
    check_writable(Path.cwd())
except OSError as exc:
    sys.exit(f"webcam3d: {exc}")
setup_output_cache(Path.cwd())  # --cache (workflow/profiles/default) needs a location

TWINS = {ds: e["twin"] for ds, e in DATASETS.items() if e["twin"]}


wildcard_constraints:
    ds="|".join(DATASETS) or "NONE",
    cam="[A-Za-z0-9-]+",
    pair="[A-Za-z0-9-]+__[A-Za-z0-9-]+",


def cameras(ds):
    return sorted(DATASETS[ds]["cameras"])


def pairs(ds):
    return DATASETS[ds]["pairs"]


def camera_entry(wc):
    return DATASETS[wc.ds]["cameras"][wc.cam]


def camera_source(wc):
    """The camera's video, or its supplied tracks file."""
    c = camera_entry(wc)
    return c.get("video") or c["tracks"]


def dataset_entry(wc):
    return DATASETS[wc.ds]


def twin_manifest(wc):
    """The twin's manifest when the dataset is generated, else nothing."""
    e = DATASETS[wc.ds]
    return [f"{e['twin_dir']}/manifest.json"] if e["twin"] else []


def per_camera(pattern):
    """Input function: `pattern` (with {ds} and {cam}) for every camera of the dataset."""

    def fn(wc):
        return [pattern.format(ds=wc.ds, cam=c) for c in cameras(wc.ds)]

    return fn


def all_datasets_inputs(wc):
    return [f"results/{ds}/dataset.json" for ds in DATASETS]
