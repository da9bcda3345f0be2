# webcam3d: cameras, sync, static structure and object trajectories from webcam videos.
# Table of contents; the stages are in rules/, their logic in src/webcam3d/.
from snakemake.utils import min_version

min_version("9.0")


configfile: "config/config.yaml"
configfile: "config/datasets.yaml"


include: "rules/common.smk"
include: "rules/synth.smk"
include: "rules/frames.smk"
include: "rules/tracking.smk"
include: "rules/matching.smk"
include: "rules/calibration.smk"
include: "rules/sync.smk"
include: "rules/reconstruction.smk"
include: "rules/summary.smk"
include: "rules/report.smk"
include: "rules/record.smk"


rule all:
    default_target: True
    input:
        "results/all_datasets",
