# Reports: results/{ds}/report.html, self-contained (webcam3d.report). The index of all
# datasets (results/all_datasets/index.html) is written by rule all_datasets.
from types import SimpleNamespace


def report_gt_dir(wc):
    """The dataset's ground-truth folder (twins: generated; user datasets: optional)."""
    e = DATASETS[wc.ds]
    return f"{e['twin_dir']}/ground_truth" if e["twin"] else e.get("ground_truth")


def all_gt_dirs(wc):
    return {ds: report_gt_dir(SimpleNamespace(ds=ds)) for ds in DATASETS}


rule report:
    input:
        dataset="results/{ds}/dataset.json",
        cameras=per_camera("results/{ds}/cams/{cam}/camera.json"),
        manifest=twin_manifest,
    output:
        report(
            "results/{ds}/report.html",
            caption="../workflow/report/dataset_report.rst",
            category="Datasets",
            subcategory="{ds}",
            labels={"dataset": "{ds}", "page": "report"},
        ),
    params:
        gt_dir=report_gt_dir,
        code=code_version("report", "camera"),
    log:
        "logs/{ds}/report.log",
    script:
        "../workflow/scripts/report.py"
