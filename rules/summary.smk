# Per dataset facts and the all-datasets tables (results/all_datasets).


rule dataset_info:
    input:
        cameras=per_camera("results/{ds}/cams/{cam}/camera.json"),
        manifest=twin_manifest,
    output:
        "results/{ds}/dataset.json",
    params:
        entry=dataset_entry,
        code=code_version("summary", "io"),
    log:
        "logs/{ds}/dataset_info.log",
    script:
        "../workflow/scripts/dataset_info.py"


rule all_datasets:
    input:
        datasets=all_datasets_inputs,
    output:
        directory("results/all_datasets"),
    params:
        code=code_version("summary", "io"),
    log:
        "logs/all_datasets.log",
    script:
        "../workflow/scripts/all_datasets.py"
