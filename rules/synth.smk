# Synthetic twins of the paper's datasets: one rule per twin dataset, so each is generated
# once and again only when its spec, seed or the generator's code changes.
import dataclasses

from webcam3d import synth as w3synth

for _ds, _twin in TWINS.items():
    _dir = DATASETS[_ds]["twin_dir"]
    _cams = w3synth.twin_cameras(_twin)

    rule:
        name:
            f"synth_{_ds}"
        output:
            videos=expand(f"{_dir}/{{cam}}.mp4", cam=_cams),
            backgrounds=expand(f"{_dir}/background_{{cam}}.png", cam=_cams),
            cameras=f"{_dir}/ground_truth/cameras.json",
            objects=f"{_dir}/ground_truth/objects.parquet",
            visibility=f"{_dir}/ground_truth/visibility.parquet",
            points=f"{_dir}/ground_truth/points3d.parquet",
            control_points=f"{_dir}/control_points.csv",
            manifest=f"{_dir}/manifest.json",
        log:
            f"logs/synth/{_ds}.log",
        benchmark:
            f"logs/benchmark/synth/{_ds}.tsv"
        conda:
            "../envs/webcam3d.yaml"
        params:
            twin=_twin,
            spec=dataclasses.asdict(w3synth.TWINS[_twin]),
            seed=DATASETS[_ds].get("seed", config["seed"]),
            duration=DATASETS[_ds].get("duration"),
            code=code_version("synth", "camera", "io", "schemas"),
        script:
            "../workflow/scripts/synth_twin.py"
