"""Rule adapter: the self-contained HTML report of one dataset."""
import logging
import time
from pathlib import Path

from webcam3d.report.pages import dataset_report
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
t = time.time()
ds_dir = Path(snakemake.input.dataset).parent
dataset_report(ds_dir, snakemake.output[0], name=snakemake.wildcards.ds, gt_dir=snakemake.params.gt_dir)
logging.info("wrote %s in %.1f s", snakemake.output[0], time.time() - t)
