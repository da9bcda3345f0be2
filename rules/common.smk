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


# ---- matching stage (rules/matching.smk)
def pair_backgrounds(wc):
    a, b = w3c.split_pair(wc.pair)
    return {
        "a": f"results/{wc.ds}/cams/{a}/background.png",
        "b": f"results/{wc.ds}/cams/{b}/background.png",
    }


def pair_extra_frames(wc):
    """Videos and sampled-frame tables of both cameras when matching.extra_frames > 0."""
    if not config["matching"]["extra_frames"]:
        return {}
    a, b = w3c.split_pair(wc.pair)
    cams = DATASETS[wc.ds]["cameras"]
    if not (cams[a].get("video") and cams[b].get("video")):
        return {}
    return {
        "video_a": cams[a]["video"],
        "video_b": cams[b]["video"],
        "frames_a": f"results/{wc.ds}/cams/{a}/frames.parquet",
        "frames_b": f"results/{wc.ds}/cams/{b}/frames.parquet",
    }


def pair_calibration(wc):
    """Single-view calibrations of both cameras, if enabled and a rule makes them."""
    if not config["verification"]["use_calibration"]:
        return {}
    if "calib_single" not in {r.name for r in workflow.rules}:
        return {}
    a, b = w3c.split_pair(wc.pair)
    return {
        "calib_a": f"results/{wc.ds}/cams/{a}/calib_single.json",
        "calib_b": f"results/{wc.ds}/cams/{b}/calib_single.json",
    }


def matcher_conf(wc):
    """The `matching.<matcher>` settings plus the shared dedup radius."""
    return config["matching"][wc.matcher] | {"dedup_px": config["matching"]["dedup_px"]}


def pair_matching_outputs(ds):
    """Every verified record of a dataset (all pairs, matchers, estimators)."""
    return expand(
        "results/{ds}/pairs/{pair}/verified_{matcher}_{estimator}.json",
        ds=ds,
        pair=pairs(ds),
        matcher=["sift", "learned"],
        estimator=["ransac", "magsac"],
    )


def matching_summary_inputs(wc):
    return pair_matching_outputs(wc.ds)


# ---- reports (rules/report.smk)
def gt_dir_of(ds):
    """The dataset's ground-truth folder (twins: generated; user datasets: optional)."""
    e = DATASETS[ds]
    return f"{e['twin_dir']}/ground_truth" if e["twin"] else e.get("ground_truth")


def report_gt_dir(wc):
    return gt_dir_of(wc.ds)


def all_gt_dirs(wc):
    return {ds: gt_dir_of(ds) for ds in DATASETS}


def report_stage_inputs(wc):
    """The stage outputs a dataset's report reads, for the stages this workflow has (so the
    report is rebuilt when they change); stages not in the workflow show "not run"."""
    names = {r.name for r in workflow.rules}
    out = []
    if "matching_summary" in names:
        out.append(f"results/{wc.ds}/matching.parquet")
    return out


# ---- ingest (rules/record.smk)
def recording_entry(wc):
    return config.get("recordings", {})[wc.name]


def recording_targets():
    return [f"recordings/{name}/recorded.json" for name in config.get("recordings", {})]
