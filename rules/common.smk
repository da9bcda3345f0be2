# Input functions, wildcard constraints and the validated configuration.
# Real logic (validation, dataset resolution, per-camera settings) is in webcam3d.config.
import sys
from pathlib import Path

sys.path.insert(0, str(Path(workflow.basedir) / "src"))

from webcam3d import config as w3c
from webcam3d.provenance import code_version

try:
    config = w3c.validate(
        config,
        w3c.load_schema(Path(workflow.basedir) / "workflow/schemas/config.schema.yaml"),
    )
    DATASETS = w3c.resolve_datasets(config)
except w3c.ConfigError as exc:
    sys.exit(f"webcam3d: configuration error: {exc}")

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


# ---- reconstruction stage (rules/reconstruction.smk)
def _has_rule(name):
    return name in {r.name for r in workflow.rules}


def recon_inputs(wc):
    """Everything a variant reads, limited to the stages that exist in this workflow."""
    init = wc.variant.split("-")[0]
    estimator = wc.variant.split("-")[1]
    ds, cams, prs = wc.ds, cameras(wc.ds), pairs(wc.ds)
    out = {"cameras": [f"results/{ds}/cams/{c}/camera.json" for c in cams]}
    out["verified"] = expand(
        "results/{ds}/pairs/{pair}/verified_{matcher}_{estimator}.json",
        ds=ds, pair=prs, matcher=config["reconstruction"]["matchers"], estimator=estimator,
    )
    if _has_rule("calib_single"):
        out["calib_single"] = [f"results/{ds}/cams/{c}/calib_single.json" for c in cams]
    if init == "two" and _has_rule("calib_two_view"):
        out["calib_two"] = [f"results/{ds}/pairs/{p}/calib_two_view.json" for p in prs]
    if _has_rule("tracks"):
        out["tracks"] = [f"results/{ds}/cams/{c}/tracks.parquet" for c in cams]
    if _has_rule("sync"):
        out["sync"] = f"results/{ds}/sync.json"
    return out


def recon_variants(wc):
    return [f"results/{wc.ds}/variants/{v}" for v in config["reconstruction"]["variants"]]
