# Per camera: camera facts (size, fps, frame count) of every camera; frame sampling and the
# static background of the cameras with images (a camera that supplies only tracks has none).


rule camera:
    input:
        source=camera_source,
    output:
        camera="results/{ds}/cams/{cam}/camera.json",
    log:
        "logs/{ds}/camera/{cam}.log",
    conda:
        "../envs/webcam3d.yaml"
    params:
        camera=camera_input,
        code=script_code("camera.py"),
    script:
        "../workflow/scripts/camera.py"


rule frames:
    input:
        video=camera_video,
    output:
        frames="results/{ds}/cams/{cam}/frames.parquet",
        background="results/{ds}/cams/{cam}/background.png",
    log:
        "logs/{ds}/frames/{cam}.log",
    cache: True
    conda:
        "../envs/webcam3d.yaml"
    resources:
        mem_mb=frames_mem_mb,
    params:
        camera=camera_input,  # the camera's identity (video, fps): part of the cache key
        conf=config["frames"],
        code=script_code("frames.py"),
    script:
        "../workflow/scripts/frames.py"
