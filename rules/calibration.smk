# Self-calibration: single view per camera (lines, vanishing points) and two views per pair
# (F with two division distortions, then both focals). Logic in webcam3d.calib. Cameras that
# supply only tracks, and their pairs, have no images to calibrate from: the table lists them
# with the status "no images (tracks only)".


rule calib_single:
    input:
        background="results/{ds}/cams/{cam}/background.png",
        camera="results/{ds}/cams/{cam}/camera.json",
    output:
        calib="results/{ds}/cams/{cam}/calib_single.json",
        figure=report(
            "results/{ds}/cams/{cam}/calib_single.png",
            caption="../workflow/report/calib_single.rst",
            category="Calibration",
        ),
    log:
        "logs/{ds}/calib_single/{cam}.log",
    benchmark:
        "logs/benchmark/{ds}/calib_single/{cam}.tsv"
    conda:
        "../envs/webcam3d.yaml"
    resources:
        mem_mb=MEM_MB["calib_single"],
    params:
        conf=config["calibration"] | {"seed": config["seed"]},
        code=script_code("calib_single.py"),
    script:
        "../workflow/scripts/calib_single.py"


rule calib_two_view:
    input:
        unpack(calib_anchors),
        verified=calib_matches("verified"),
        verified_json=calib_matches("verified_json"),
        tentative=calib_matches("tentative"),
        camera_a=pair_camera("a", "camera.json"),
        camera_b=pair_camera("b", "camera.json"),
        background_a=pair_camera("a", "background.png"),
        background_b=pair_camera("b", "background.png"),
    output:
        calib="results/{ds}/pairs/{pair}/calib_two_view.json",
        undistorted_a=report(
            "results/{ds}/pairs/{pair}/undistorted_two_view_a.png",
            caption="../workflow/report/calib_undistorted.rst",
            category="Calibration",
        ),
        undistorted_b=report(
            "results/{ds}/pairs/{pair}/undistorted_two_view_b.png",
            caption="../workflow/report/calib_undistorted.rst",
            category="Calibration",
        ),
    log:
        "logs/{ds}/calib_two_view/{pair}.log",
    benchmark:
        "logs/benchmark/{ds}/calib_two_view/{pair}.tsv"
    conda:
        "../envs/webcam3d.yaml"
    resources:
        mem_mb=MEM_MB["calib_two_view"],
    params:
        conf=config["calibration"] | {"seed": config["seed"]},
        code=script_code("calib_two_view.py"),
    script:
        "../workflow/scripts/calib_two_view.py"


rule calibration_table:
    input:
        unpack(calibration_table_inputs),
    output:
        "results/{ds}/calibration.csv",
    log:
        "logs/{ds}/calibration_table.log",
    conda:
        "../envs/webcam3d.yaml"
    params:
        tracks_only=tracks_only_of_dataset,
        code=script_code("calibration_table.py"),
    script:
        "../workflow/scripts/calibration_table.py"
