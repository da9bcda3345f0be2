"""Rule adapter: one dataset's matching table (paper Table 2 layout, per pair); pairs with a
camera that supplies only tracks are listed with the status "no images (tracks only)"."""
import logging

from webcam3d import io, schemas, verification
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
table = verification.summary_table(snakemake.input.records, without_images=snakemake.params.without_images)
io.write_table(table, snakemake.output[0], schemas.MATCHING_SUMMARY)
