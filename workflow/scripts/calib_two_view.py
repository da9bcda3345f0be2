"""Rule adapter: two-view calibration of one pair (calib_two_view.json, undistorted PNGs)."""
import logging

from webcam3d.calib import stage
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
i, o = snakemake.input, snakemake.output
conf = {k: v for k, v in snakemake.params.conf.items() if k in ("two_view", "seed")}
stage.main_two_view(
    conf, i.verified, i.verified_json, i.tentative, i.camera_a, i.camera_b, o.calib,
    i.background_a, i.background_b, o.undistorted_a, o.undistorted_b,
    i.get("calib_single_a"), i.get("calib_single_b"),
)
