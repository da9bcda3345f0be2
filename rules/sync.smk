# Per pair and per dataset: synchronisation from object trajectories (webcam3d.sync).

SYNC_CONF = dict(config["sync"], seed=config["seed"])


def sync_pair_cams(wc):
    return wc.pair.split("__")


def sync_pair_inputs(wc):
    a, b = sync_pair_cams(wc)
    out = {
        "tracks_a": f"results/{wc.ds}/cams/{a}/tracks.parquet",
        "tracks_b": f"results/{wc.ds}/cams/{b}/tracks.parquet",
        "camera_a": f"results/{wc.ds}/cams/{a}/camera.json",
        "camera_b": f"results/{wc.ds}/cams/{b}/camera.json",
    }
    sf = config["sync"].get("static_F")
    if sf:
        out["verified"] = (
            f"results/{wc.ds}/pairs/{wc.pair}/verified_{sf['matcher']}_{sf['estimator']}.json"
        )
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


rule sync_pair:
    input:
        unpack(sync_pair_inputs),
    output:
        json="results/{ds}/pairs/{pair}/sync.json",
        png=report(
            "results/{ds}/pairs/{pair}/sync.png",
            caption="../workflow/report/sync.rst",
            category="Synchronisation",
        ),
    log:
        "logs/{ds}/sync/{pair}.log",
    benchmark:
        "logs/benchmark/{ds}/sync/{pair}.tsv"
    params:
        conf=SYNC_CONF,
        cams=sync_pair_cams,
        code=code_version("sync", "io", "schemas"),
    script:
        "../workflow/scripts/sync_pair.py"


rule sync_dataset:
    input:
        unpack(sync_dataset_inputs),
    output:
        json="results/{ds}/sync.json",
    log:
        "logs/{ds}/sync/dataset.log",
    params:
        cameras=sync_camera_order,
        max_residual_frames=config["sync"]["max_residual_frames"],
        code=code_version("sync", "io"),
    script:
        "../workflow/scripts/sync_dataset.py"
