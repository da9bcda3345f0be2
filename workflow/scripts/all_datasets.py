"""Rule adapter: the all-datasets tables."""
import logging

from pathlib import Path

from webcam3d import report, summary

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
summary.write_all_datasets(snakemake.input.datasets, snakemake.output[0])
ds_dirs = [Path(p).parent for p in snakemake.input.datasets]
report.summary_report(ds_dirs, Path(snakemake.output[0]) / "index.html", gt_dirs=snakemake.params.gt_dirs)
