"""Rule adapter: copy the recommended variant (rule without ground truth) to reconstruction/."""
import logging

from webcam3d.recon import main as recon
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
one_line_input_errors()
recon.choose_recommended(snakemake.input.variants, snakemake.output[0])
