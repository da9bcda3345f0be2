"""Rule adapter: the all-datasets tables."""
import logging

from pathlib import Path

from webcam3d.report.summary_page import summary_report
from webcam3d.report import calibration_table, summary
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
summary.write_all_datasets(snakemake.input.datasets, snakemake.output[0])
summary.write_matching_table(snakemake.input.matching, snakemake.output[0])
calibration_table.write_all(snakemake.input.calibration, snakemake.output[0])
ds_dirs = [Path(p).parent for p in snakemake.input.datasets]
summary.write_sync_table(ds_dirs, snakemake.output[0], gt_dirs=snakemake.params.gt_dirs)
summary.write_reconstruction_table(ds_dirs, snakemake.output[0])
summary_report(ds_dirs, Path(snakemake.output[0]) / "index.html", gt_dirs=snakemake.params.gt_dirs)
