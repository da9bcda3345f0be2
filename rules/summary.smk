# Per dataset facts and the all-datasets tables (results/all_datasets).


rule dataset_info:
    input:
        cameras=per_camera("results/{ds}/cams/{cam}/camera.json"),
        manifest=twin_manifest,
    output:
        "results/{ds}/dataset.json",
    log:
        "logs/{ds}/dataset_info.log",
    conda:
        "../envs/webcam3d.yaml"
    params:
        entry=dataset_entry,
        code=script_code("dataset_info.py"),
    script:
        "../workflow/scripts/dataset_info.py"


rule all_datasets:
    input:
        datasets=all_datasets_inputs,
        reports=expand("results/{ds}/report.html", ds=DATASETS),
        matching=expand("results/{ds}/matching.parquet", ds=DATASETS),
        calibration=expand("results/{ds}/calibration.csv", ds=DATASETS),
        sync=all_sync_inputs,
        reconstruction=all_recon_inputs,
    output:
        directory("results/all_datasets"),
    log:
        "logs/all_datasets.log",
    conda:
        "../envs/webcam3d.yaml"
    params:
        gt_dirs=all_gt_dirs,
        code=script_code("all_datasets.py"),
    script:
        "../workflow/scripts/all_datasets.py"
