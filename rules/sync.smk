# Per pair and per dataset: synchronisation from object trajectories (webcam3d.sync).
# Input functions are in common.smk.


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
    conda:
        "../envs/webcam3d.yaml"
    resources:
        mem_mb=MEM_MB["sync"],
    params:
        conf=sync_conf,
        use_calibration=config["sync"]["use_calibration"],
        use_two_view=config["sync"].get("use_two_view", True),
        cams=sync_pair_cams,
        tracks_only=tracks_only_of_pair,
        code=script_code("sync_pair.py"),
    script:
        "../workflow/scripts/sync_pair.py"


rule sync_dataset:
    input:
        unpack(sync_dataset_inputs),
    output:
        json="results/{ds}/sync.json",
    log:
        "logs/{ds}/sync/dataset.log",
    conda:
        "../envs/webcam3d.yaml"
    params:
        cameras=sync_camera_order,
        max_residual_frames=config["sync"]["max_residual_frames"],
        cycle_tol_frames=config["sync"].get("cycle_tol_frames", 2.0),
        code=script_code("sync_dataset.py"),
    script:
        "../workflow/scripts/sync_dataset.py"
