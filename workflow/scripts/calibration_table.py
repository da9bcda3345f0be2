"""Rule adapter: one dataset's calibration table (results/{ds}/calibration.csv); cameras that
supply only tracks are listed with the status "no images (tracks only)"."""
import logging
from pathlib import Path

from webcam3d.report import calibration_table
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
i = snakemake.input
gt_dir = Path(i.gt[0]).parent if i.gt else None
calibration_table.main(i.single, i.two, gt_dir, snakemake.wildcards.ds, snakemake.output[0],
                       tracks_only=snakemake.params.tracks_only)
