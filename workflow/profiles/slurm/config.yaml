# Cluster profile for SLURM (snakemake-executor-plugin-slurm; install it beside snakemake:
#   .venv/bin/pip install snakemake-executor-plugin-slurm
# then, from a login node, with the repository on a file system the nodes share:
#   .venv/bin/snakemake --workflow-profile workflow/profiles/slurm results/all_datasets
# Snakemake stays on the login node and submits one SLURM job per rule job; every job
# re-reads the config and the library from the shared checkout and communicates only through
# files (nothing assumes one host or one process: tests/workflow/test_cluster.py runs the
# workflow with --executor cluster-generic and a submit script that starts each job as a
# detached process with a scrubbed environment).
#
# Edit slurm_partition / slurm_account for your site. Resources are per rule job: every heavy
# rule declares its own mem_mb (rules/common.smk MEM_MB, measured peaks in docs/benchmarks/);
# runtime (minutes) is what a twin of the paper's size needs with headroom.
executor: slurm
jobs: 100                      # jobs in the queue at once
latency-wait: 60               # seconds to wait for outputs to appear on the shared FS
retries: 1                     # one resubmission on node failure
rerun-incomplete: true
rerun-triggers: [mtime, params, input, software-env, code]
show-failed-logs: true
# The between-workflow cache (cache: True rules) needs a location every node can read:
# export SNAKEMAKE_OUTPUT_CACHE=/shared/cache/webcam3d before running. (Snakemake 9.27 stores
# and restores cached outputs only for jobs it runs locally, so on a cluster it mostly saves
# work for later local runs; the DAG's up-to-date checks work as usual.)
cache: []
default-resources:
  slurm_partition: "main"      # your partition
  slurm_account: ""            # your account, if the site needs one
  mem_mb: 2000
  runtime: 30
  cpus_per_task: 1
set-threads:
  frames: 1
set-resources:
  # per camera: decodes the sampled frames of the video once
  frames:
    runtime: 30
  # per dataset/all datasets: small JSON/table work
  dataset_info:
    mem_mb: 1000
    runtime: 10
  all_datasets:
    mem_mb: 1000
    runtime: 10
  tracking:
    runtime: 120               # per camera, every frame of the video
  reconstruct_variant:
    runtime: 120               # per dataset and variant, GTSAM
