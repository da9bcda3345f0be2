# Reports: results/{ds}/report.html, self-contained (webcam3d.report). The index of all
# datasets (results/all_datasets/index.html) is written by rule all_datasets.


rule report:
    input:
        dataset="results/{ds}/dataset.json",
        cameras=per_camera("results/{ds}/cams/{cam}/camera.json"),
        manifest=twin_manifest,
        stages=report_stage_inputs,
    output:
        report(
            "results/{ds}/report.html",
            caption="../workflow/report/dataset_report.rst",
            category="Datasets",
            subcategory="{ds}",
            labels={"dataset": "{ds}", "page": "report"},
        ),
    log:
        "logs/{ds}/report.log",
    conda:
        "../envs/webcam3d.yaml"
    resources:
        mem_mb=MEM_MB["report"],
    params:
        gt_dir=report_gt_dir,
        code=script_code("report.py"),
    script:
        "../workflow/scripts/report.py"
