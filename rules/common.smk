# Input functions, wildcard constraints and the validated configuration.
# Real logic (validation, dataset resolution, per-camera settings) is in webcam3d.config;
# the twins' camera names come from webcam3d.synth (only the workflow knows the generator).
import sys
from pathlib import Path

sys.path.insert(0, str(Path(workflow.basedir) / "src"))

from webcam3d import config as w3c
from webcam3d import sources as w3src
from webcam3d import synth as w3synth
from webcam3d.provenance import code_for
from webcam3d.cache import check_writable, setup_output_cache

# per-camera stage sections (datasets.<ds>.cameras.<cam>.<stage>), settings of that stage only
STAGE_SECTIONS = ("tracking",)

# Every input is checked here, before the first job: the config files as written (keys given
# twice), the merged config against the schema, each dataset's files (videos probed; tracks,
# control points and ground truth read row by row) and the presets. A YAML syntax error in a
# --configfile stops Snakemake itself before this file runs.
try:
    config, DATASETS = w3c.prepare(
        config,
        w3c.load_schema(Path(workflow.basedir) / "workflow/schemas/config.schema.yaml"),
        twins={t: w3synth.twin_cameras(t) for t in w3synth.TWINS},
        stages=STAGE_SECTIONS,
        files=workflow.configfiles,
    )
except w3c.ConfigError as exc:
    sys.exit(w3c.exit_message(exc))

try:
    check_writable(Path.cwd())
except OSError as exc:
    sys.exit(f"webcam3d: {exc}")
setup_output_cache(Path.cwd())  # --cache (workflow/profiles/default) needs a location

TWINS = {ds: e["twin"] for ds, e in DATASETS.items() if e["twin"]}

# Memory (MB) each heavy job reserves (`resources: mem_mb`): a little above the peak resident
# memory measured on the twins and on 3840x2160 inputs (docs/benchmarks/workflow.md). The
# learned matcher's peak is bounded by matching.<matcher>.max_long_side.
MEM_MB = {
    "synth": 1500,
    "tracking": 2500,
    "match_sift": 1500,
    "match_learned": 6000,
    "verify": 1000,
    "calib_single": 1500,
    "calib_two_view": 1500,
    "sync": 2500,
    "reconstruction": 3000,
    "report": 1500,
}


wildcard_constraints:
    ds="|".join(DATASETS) or "NONE",
    cam="[A-Za-z0-9-]+",
    pair="[A-Za-z0-9-]+__[A-Za-z0-9-]+",


def has_rule(name):
    """Whether the workflow includes a rule of that name (a stage's outputs can be inputs)."""
    return name in {r.name for r in workflow.rules}


def script_code(script):
    """The `code` param of a rule: hash of the webcam3d modules that its script
    workflow/scripts/<script> imports, followed transitively (webcam3d.provenance)."""
    return code_for(Path(workflow.basedir) / "workflow/scripts" / script)


def cameras(ds):
    return sorted(DATASETS[ds]["cameras"])


def pairs(ds):
    return DATASETS[ds]["pairs"]


# Cameras that supply only tracks have no images: no frames, single-view calibration or static
# matching (nor verification, two-view calibration) is scheduled for them or their pairs; the
# stages that summarise those give them the status w3src.NO_IMAGES (webcam3d.sources).
def image_cameras(ds):
    """Cameras of the dataset that have images (a video)."""
    return [c for c in cameras(ds) if w3src.has_images(DATASETS[ds]["cameras"][c])]


def image_pairs(ds):
    """Pairs of the dataset whose two cameras have images (the pairs that are matched)."""
    return [
        p
        for p in pairs(ds)
        if not w3src.pair_without_images(p, DATASETS[ds]["cameras"])
    ]


def pair_has_images(wc):
    return not w3src.pair_without_images(wc.pair, DATASETS[wc.ds]["cameras"])


def tracks_only_of_dataset(wc):
    """Param function: the dataset's cameras without images."""
    return w3src.tracks_only(DATASETS[wc.ds]["cameras"])


def pairs_without_images_of_dataset(wc):
    """Param function: {pair: its cameras without images} for the pairs that are not matched."""
    cams = DATASETS[wc.ds]["cameras"]
    without = {p: w3src.pair_without_images(p, cams) for p in pairs(wc.ds)}
    return {p: c for p, c in without.items() if c}


def tracks_only_of_pair(wc):
    """Param function: the pair's cameras without images."""
    return w3src.pair_without_images(wc.pair, DATASETS[wc.ds]["cameras"])


def camera_entry(wc):
    return DATASETS[wc.ds]["cameras"][wc.cam]


def camera_source(wc):
    """The camera's video, or its supplied tracks file."""
    c = camera_entry(wc)
    return c.get("video") or c["tracks"]


def camera_video(wc):
    """The camera's video; a camera that supplies only tracks has no frames or background."""
    c = camera_entry(wc)
    if not w3src.has_images(c):
        raise ValueError(
            f"datasets.{wc.ds}.cameras.{wc.cam}: {w3src.no_images_reason([wc.cam], 'to sample frames from')}"
        )
    return c["video"]


def camera_input(wc):
    """The camera's input entry (video or tracks, fps, size, intrinsics) without per-stage
    settings, so that changing e.g. its tracker does not rerun its other rules."""
    return {k: v for k, v in camera_entry(wc).items() if k not in STAGE_SECTIONS}


def tracking_background(wc):
    """The frames stage's background of a camera whose tracker starts from it
    (tracking.background: video), else nothing: the other trackers do not depend on it.
    """
    conf = w3c.stage_conf(config, DATASETS, wc.ds, wc.cam, "tracking")
    video = camera_entry(wc).get("video")
    return (
        f"results/{wc.ds}/cams/{wc.cam}/background.png"
        if video and conf.get("background") == "video"
        else []
    )


def camera_stage_conf(stage, without=()):
    """Param function: the `stage` settings of one camera (global, then dataset, then camera),
    less the keys in `without` (settings the outputs do not depend on, e.g. threads)."""

    def fn(wc):
        conf = w3c.stage_conf(config, DATASETS, wc.ds, wc.cam, stage)
        return {k: v for k, v in conf.items() if k not in without}

    return fn


def camera_stage_threads(stage, default=1):
    """Threads function: the `threads` setting of one camera's `stage` (Snakemake caps it
    at --cores)."""

    def fn(wc):
        conf = w3c.stage_conf(config, DATASETS, wc.ds, wc.cam, stage)
        return int(conf.get("threads", default))

    return fn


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


def all_sync_inputs(wc):
    """Each dataset's joint sync.json (read by the all-datasets sync table)."""
    return (
        [f"results/{ds}/sync.json" for ds in DATASETS]
        if has_rule("sync_dataset")
        else []
    )


def all_recon_inputs(wc):
    """Every variant and the recommended reconstruction of each dataset (reconstruction table)."""
    if not has_rule("recommended_reconstruction"):
        return []
    return [
        p
        for ds in DATASETS
        for p in [f"results/{ds}/reconstruction", *variant_dirs(ds)]
    ]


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
    if not has_rule("calib_single"):
        return {}
    a, b = w3c.split_pair(wc.pair)
    return {
        "calib_a": f"results/{wc.ds}/cams/{a}/calib_single.json",
        "calib_b": f"results/{wc.ds}/cams/{b}/calib_single.json",
    }


def frames_mem_mb(wc, input):
    """Resources function: the memory of the camera's frames job, from its video's size
    (webcam3d.frames.peak_memory_mb; Snakemake evaluates it again once the video exists, so
    the 1920x1080 assumed for a twin not yet rendered only shows in a dry run)."""
    from webcam3d import frames
    from webcam3d.io import video_info

    size = (1920, 1080)
    if Path(input.video).is_file():
        info = video_info(input.video)
        size = (info["width"], info["height"])
    return frames.peak_memory_mb(*size, frames.FramesConf.from_dict(config["frames"]))


def match_mem_mb(wc):
    """Resources function: the memory a tentative-matching job reserves (per matcher)."""
    return MEM_MB[f"match_{wc.matcher}"]


def matcher_conf(wc):
    """The `matching.<matcher>` settings plus the shared dedup radius."""
    return config["matching"][wc.matcher] | {"dedup_px": config["matching"]["dedup_px"]}


def pair_matching_outputs(ds):
    """Every verified record of a dataset (pairs with images, all matchers, estimators)."""
    return expand(
        "results/{ds}/pairs/{pair}/verified_{matcher}_{estimator}.json",
        ds=ds,
        pair=image_pairs(ds),
        matcher=["sift", "learned"],
        estimator=["ransac", "magsac"],
    )


def matching_summary_inputs(wc):
    return pair_matching_outputs(wc.ds)


# ---- calibration stage (rules/calibration.smk)
def calib_matches(kind):
    """Input function: the pair's matches that feed two-view calibration (config matcher,
    estimator); kind is verified, verified_json or tentative."""

    def fn(wc):
        m, e = config["calibration"]["matcher"], config["calibration"]["estimator"]
        base = f"results/{wc.ds}/pairs/{wc.pair}"
        return {
            "verified": f"{base}/verified_{m}_{e}.parquet",
            "verified_json": f"{base}/verified_{m}_{e}.json",
            "tentative": f"{base}/matches_{m}.parquet",
        }[kind]

    return fn


def pair_camera(side, what):
    """Input function: camera.json or background.png of camera a or b of the pair."""

    def fn(wc):
        cam = w3c.split_pair(wc.pair)[0 if side == "a" else 1]
        return f"results/{wc.ds}/cams/{cam}/{what}"

    return fn


def calibration_table_inputs(wc):
    """Every calibration record of a dataset, plus its ground-truth cameras when known."""
    gt = DATASETS[wc.ds].get("ground_truth")
    return {
        "single": [
            f"results/{wc.ds}/cams/{c}/calib_single.json" for c in image_cameras(wc.ds)
        ],
        "two": [
            f"results/{wc.ds}/pairs/{p}/calib_two_view.json" for p in image_pairs(wc.ds)
        ],
        "gt": [f"{gt}/cameras.json"] if gt else [],
    }


def calib_anchors(wc):
    """Single-view calibrations of both cameras when calibration.anchor_single is on."""
    if not config["calibration"]["anchor_single"]:
        return {}
    a, b = w3c.split_pair(wc.pair)
    return {
        "calib_single_a": f"results/{wc.ds}/cams/{a}/calib_single.json",
        "calib_single_b": f"results/{wc.ds}/cams/{b}/calib_single.json",
    }


# ---- synchronisation (rules/sync.smk)
def sync_pair_cams(wc):
    return list(w3c.split_pair(wc.pair))


def sync_conf(wc):
    """The `sync` settings with the global seed (webcam3d.sync.SyncConf fields)."""
    return {
        k: v
        for k, v in config["sync"].items()
        if k
        not in (
            "static_F",
            "max_residual_frames",
            "cycle_tol_frames",
            "use_calibration",
            "use_two_view",
        )
    } | {
        "seed": config["seed"],
        # candidate edges of ambiguous pairs only serve the cycle check of > 2 cameras (their refinement costs CPU)
        "candidates": config["sync"].get("candidates", True)
        and len(cameras(wc.ds)) > 2,
    }


def sync_pair_inputs(wc):
    """Tracks and camera facts of both cameras, the verified static F (sync.static_F), the
    single-view calibrations (sync.use_calibration) and the two-view calibration
    (sync.use_two_view) when a rule makes them and both cameras have images."""
    a, b = sync_pair_cams(wc)
    out = {
        "tracks_a": f"results/{wc.ds}/cams/{a}/tracks.parquet",
        "tracks_b": f"results/{wc.ds}/cams/{b}/tracks.parquet",
        "camera_a": f"results/{wc.ds}/cams/{a}/camera.json",
        "camera_b": f"results/{wc.ds}/cams/{b}/camera.json",
    }
    if not pair_has_images(wc):
        return out
    sf = config["sync"].get("static_F")
    if sf and has_rule("verify_pair"):
        stem = f"results/{wc.ds}/pairs/{wc.pair}/verified_{sf['matcher']}_{sf['estimator']}"
        out["verified"] = f"{stem}.json"
        out["verified_matches"] = f"{stem}.parquet"
    if config["sync"]["use_calibration"] and has_rule("calib_single"):
        out["calib_a"] = f"results/{wc.ds}/cams/{a}/calib_single.json"
        out["calib_b"] = f"results/{wc.ds}/cams/{b}/calib_single.json"
    if config["sync"].get("use_two_view", True) and has_rule("calib_two_view"):
        out["calib_two_view"] = f"results/{wc.ds}/pairs/{wc.pair}/calib_two_view.json"
    return out


def sync_dataset_inputs(wc):
    return {
        "pairs": [f"results/{wc.ds}/pairs/{p}/sync.json" for p in pairs(wc.ds)],
        "cameras": [f"results/{wc.ds}/cams/{c}/camera.json" for c in cameras(wc.ds)],
    }


def sync_camera_order(wc):
    """Reference camera first (DESIGN.md: reference alpha = 1/fps, beta = 0)."""
    ref = DATASETS[wc.ds]["reference"]
    return [ref] + [c for c in cameras(wc.ds) if c != ref]


# ---- reconstruction stage (rules/reconstruction.smk)
def recon_inputs(wc):
    """Everything a variant reads, limited to the stages that exist in this workflow."""
    init = wc.variant.split("-")[0]
    estimator = wc.variant.split("-")[1]
    ds, cams, prs = wc.ds, cameras(wc.ds), pairs(wc.ds)
    out = {"cameras": [f"results/{ds}/cams/{c}/camera.json" for c in cams]}
    out["verified"] = expand(
        "results/{ds}/pairs/{pair}/verified_{matcher}_{estimator}.json",
        ds=ds,
        pair=image_pairs(ds),
        matcher=config["reconstruction"]["matchers"],
        estimator=estimator,
    )
    if has_rule("calib_single"):
        out["calib_single"] = [
            f"results/{ds}/cams/{c}/calib_single.json" for c in image_cameras(ds)
        ]
    if init == "two" and has_rule("calib_two_view"):
        out["calib_two"] = [
            f"results/{ds}/pairs/{p}/calib_two_view.json" for p in image_pairs(ds)
        ]
    if has_rule("tracking"):
        out["tracks"] = [f"results/{ds}/cams/{c}/tracks.parquet" for c in cams]
    if has_rule("sync_pair"):
        out["sync_pairs"] = [f"results/{ds}/pairs/{p}/sync.json" for p in prs]
    if has_rule("sync_dataset"):
        out["sync"] = f"results/{ds}/sync.json"
    return out


def variant_dirs(ds):
    return [f"results/{ds}/variants/{v}" for v in config["reconstruction"]["variants"]]


def recon_variants(wc):
    return variant_dirs(wc.ds)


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
    cams, prs = cameras(wc.ds), pairs(wc.ds)
    out = []
    if has_rule("matching_summary"):
        out.append(f"results/{wc.ds}/matching.parquet")
    if has_rule("tracking"):
        out += [f"results/{wc.ds}/cams/{c}/tracks.json" for c in cams]
    if has_rule("calib_single"):
        out += [
            f"results/{wc.ds}/cams/{c}/calib_single.json" for c in image_cameras(wc.ds)
        ]
    if has_rule("calib_two_view"):
        out += [
            f"results/{wc.ds}/pairs/{p}/calib_two_view.json" for p in image_pairs(wc.ds)
        ]
    if has_rule("sync_pair"):
        out += [f"results/{wc.ds}/pairs/{p}/sync.json" for p in prs]
    if has_rule("recommended_reconstruction"):
        out.append(f"results/{wc.ds}/reconstruction")
    return out


# ---- ingest (rules/record.smk)
def recording_entry(wc):
    return config.get("recordings", {})[wc.name]


def recording_targets():
    return [f"recordings/{name}/recorded.json" for name in config.get("recordings", {})]
