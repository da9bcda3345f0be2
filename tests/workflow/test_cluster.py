"""The workflow through an executor plugin (cluster-generic) with a local submit script that
starts every job as a detached process with a scrubbed environment: nothing may rely on the
main Snakemake process or on state outside the files (no shared process, no single host)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).parent))
from smk import REPO, jobs_run, snakemake  # noqa: E402

HERE = Path(__file__).parent


def tiny(tmp_path: Path, videos) -> Path:
    cfg = tmp_path / "tiny.yaml"
    cfg.write_text("datasets:\n  tiny:\n    cameras:\n" + "".join(f"      cam{i}: {{video: {v}}}\n" for i, v in enumerate(videos)))
    return cfg


def test_cluster_generic_matches_local_run(tmp_path, tiny_videos):
    cfg = tiny(tmp_path, tiny_videos)
    target = ("--configfile", str(cfg), "--", "results/tiny/dataset.json", "results/tiny/cams/cam1/background.png")
    local, cluster = tmp_path / "local", tmp_path / "cluster"
    local.mkdir(), cluster.mkdir()
    snakemake(local, "--cores", "2", *target)
    jobs_dir = tmp_path / "jobs"
    proc = snakemake(
        cluster,
        "--executor", "cluster-generic",
        "--cluster-generic-submit-cmd", str(HERE / "submit_local.sh"),
        "--cluster-generic-status-cmd", str(HERE / "status_local.sh"),
        "--jobs", "4", "--seconds-between-status-checks", "1", "--latency-wait", "5",
        *target,
        extra_env={"W3D_JOBS_DIR": str(jobs_dir)},
    )
    ran = jobs_run(proc.log)
    submitted = proc.log.count("with external jobid")
    assert submitted == len(ran) == 4, proc.log[-3000:]  # camera x 2, frames of cam1, dataset_info
    rcs = sorted(jobs_dir.glob("*.rc"))
    assert len(rcs) == 4 and all(p.read_text().strip() == "0" for p in rcs)
    for rel in ("results/tiny/cams/cam1/frames.parquet", "results/tiny/cams/cam1/background.png"):
        assert (cluster / rel).read_bytes() == (local / rel).read_bytes(), rel
    for rel in ("results/tiny/dataset.json", "results/tiny/cams/cam0/camera.json"):
        a, b = (json.loads((d / rel).read_text()) for d in (cluster, local))
        a.pop("seconds", None), b.pop("seconds", None)  # run time of the job
        assert a == b, rel
    again = snakemake(cluster, "--executor", "cluster-generic",
                      "--cluster-generic-submit-cmd", str(HERE / "submit_local.sh"),
                      "--cluster-generic-status-cmd", str(HERE / "status_local.sh"), "--jobs", "4", *target,
                      extra_env={"W3D_JOBS_DIR": str(jobs_dir)})
    assert "Nothing to be done" in again.log


def test_slurm_profile_is_valid_yaml_with_resources():
    prof = yaml.safe_load((REPO / "workflow/profiles/slurm/config.yaml").read_text())
    assert prof["executor"] == "slurm"
    assert {"mem_mb", "runtime", "slurm_partition"} <= set(prof["default-resources"])
    rules = set()
    for smk in (REPO / "rules").glob("*.smk"):
        rules |= {line.split()[1].rstrip(":") for line in smk.read_text().splitlines() if line.startswith("rule ")}
    unknown = set(prof["set-resources"]) - rules
    assert not unknown, f"set-resources names rules that do not exist: {unknown}"
