# Per camera: 2D trajectories of moving objects (or the camera's supplied tracks).
# Settings: config `tracking:`, overridden by datasets.<ds>.tracking and by
# datasets.<ds>.cameras.<cam>.tracking; the resolved per-camera dict is a param, so changing
# one camera's tracker reruns only that camera's tracking and what depends on it; `threads`
# (the cores the rule reserves) is left out of the param: it changes no output, reruns nothing.


rule tracking:
    input:
        source=camera_source,
        background=tracking_background,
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
    threads: camera_stage_threads("tracking")  # tracking.threads (config default 2; library default 1)
    resources:
        mem_mb=MEM_MB["tracking"],
    params:
        camera=camera_input,
        conf=camera_stage_conf("tracking", without=("threads",)),  # tracks do not depend on threads
        code=script_code("track.py"),
    script:
        "../workflow/scripts/track.py"
