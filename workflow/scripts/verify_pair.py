"""Rule adapter: verify one pair's tentative matches (F, inliers, reliability status)."""
import logging

from webcam3d import verification
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
inp, out = snakemake.input, snakemake.output
verification.main(
    snakemake.params.conf, snakemake.wildcards.estimator, inp.matches, inp.a, inp.b,
    out.verified, out.record, out.figure,
    calib_a=inp.get("calib_a"), calib_b=inp.get("calib_b"),
)
