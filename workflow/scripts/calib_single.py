"""Rule adapter: single-view calibration of one camera (calib_single.json, its figure)."""
import logging

from webcam3d.calib import stage
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
conf = {k: v for k, v in snakemake.params.conf.items() if k in ("single", "seed")}
stage.main_single(conf, snakemake.input.background, snakemake.input.camera, snakemake.output.calib, snakemake.output.figure)
