# Per camera: 2D trajectories of moving objects (or the camera's supplied tracks).
# Settings: config `tracking:`, overridden by datasets.<ds>.tracking and by
# datasets.<ds>.cameras.<cam>.tracking; the resolved per-camera dict is a param, so changing
# one camera's tracker reruns only that camera's tracking and what depends on it.


def tracking_threads(wildcards):
    """Cores one camera's tracking reserves: its `threads` setting (webcam3d.tracking.TrackerConf.threads,
    default 1; no preset sets it); Snakemake caps it at --cores and the script passes the
    granted number on."""
    return int(w3c.stage_conf(config, DATASETS, wildcards.ds, wildcards.cam, "tracking").get("threads", 1))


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
        conf=camera_stage_conf("tracking"),
        code=code_version("tracking", "io", "schemas"),
    script:
        "../workflow/scripts/track.py"
