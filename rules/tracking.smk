# Per camera: 2D trajectories of moving objects (or the camera's supplied tracks).
# Settings: config `tracking:`, overridden by datasets.<ds>.tracking and by
# datasets.<ds>.cameras.<cam>.tracking; the resolved per-camera dict is a param, so changing
# one camera's tracker reruns only that camera's tracking and what depends on it.


def tracking_threads(wildcards):
    """Cores one camera's tracking reserves: its `threads` setting (webcam3d.tracking.TrackerConf.threads,
    default 1; no preset sets it); Snakemake caps it at --cores and the script runs that many."""
    return int(w3c.stage_conf(config, DATASETS, wildcards.ds, wildcards.cam, "tracking").get("threads", 1))


def tracking_conf(wildcards):
    """The camera's tracking settings without `threads`: the tracks do not depend on it
    (tests/unit/test_tracking.py), so changing it reruns nothing."""
    conf = w3c.stage_conf(config, DATASETS, wildcards.ds, wildcards.cam, "tracking")
    return {k: v for k, v in conf.items() if k != "threads"}


rule tracking:
    input:
        source=camera_source,
    output:
        tracks="results/{ds}/cams/{cam}/tracks.parquet",
        info="results/{ds}/cams/{cam}/tracks.json",
        png=report(
            "results/{ds}/cams/{cam}/tracks.png",
            caption="../workflow/report/tracks.rst",
            category="Tracking",
            subcategory="{ds}",
        ),
    log:
        "logs/{ds}/tracking/{cam}.log",
    cache: True
    conda:
        "../envs/webcam3d.yaml"
    threads: tracking_threads
    params:
        camera=camera_input,
        conf=tracking_conf,
        code=code_version("tracking", "io", "schemas"),
    script:
        "../workflow/scripts/track.py"
