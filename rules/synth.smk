# Synthetic twins of the paper's datasets: one rule per twin dataset, so each is generated
# once and again only when its spec, seed or the generator's code changes. Cached between
# workflows (the output cache needs one named output per file, hence video_<cam>, ...).
import dataclasses

from webcam3d import synth as w3synth

for _ds, _twin in TWINS.items():
    _dir = DATASETS[_ds]["twin_dir"]
    _cams = w3synth.twin_cameras(_twin)

    rule:
        name:
            f"synth_{_ds}"
        output:
            **{f"video_{c}": f"{_dir}/{c}.mp4" for c in _cams},
            **{f"background_{c}": f"{_dir}/background_{c}.png" for c in _cams},
            cameras=f"{_dir}/ground_truth/cameras.json",
            objects=f"{_dir}/ground_truth/objects.parquet",
            visibility=f"{_dir}/ground_truth/visibility.parquet",
            points=f"{_dir}/ground_truth/points3d.parquet",
            control_points=f"{_dir}/control_points.csv",
            manifest=f"{_dir}/manifest.json",
        log:
            f"logs/synth/{_ds}.log",
        cache: True
        conda:
            "../envs/webcam3d.yaml"
        resources:
            mem_mb=MEM_MB["synth"],
        params:
            twin=_twin,
            spec=dataclasses.asdict(w3synth.TWINS[_twin]),
            seed=DATASETS[_ds].get("seed", config["seed"]),
            duration=DATASETS[_ds].get("duration"),
            code=script_code("synth_twin.py"),
        script:
            "../workflow/scripts/synth_twin.py"
