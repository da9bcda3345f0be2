# Per camera: frame sampling, static background, camera facts (size, fps, frame count).


rule frames:
    input:
        source=camera_source,
    output:
        frames="results/{ds}/cams/{cam}/frames.parquet",
        background="results/{ds}/cams/{cam}/background.png",
        camera="results/{ds}/cams/{cam}/camera.json",
    log:
        "logs/{ds}/frames/{cam}.log",
    cache: True
    conda:
        "../envs/webcam3d.yaml"
    params:
        camera=camera_input,
        conf=config["frames"],
        code=script_code("frames.py"),
    script:
        "../workflow/scripts/frames.py"
