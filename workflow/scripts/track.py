"""Rule adapter: track one camera's moving objects (or load its supplied tracks), then draw them."""
import logging

from webcam3d import tracking
from webcam3d.report import tracks_figure
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
one_line_input_errors()
out = snakemake.output
background, tracks, size = tracking.main(
    snakemake.params.conf, snakemake.params.camera, out.tracks, out.info, progress=False, threads=snakemake.threads,
    background=snakemake.input.get("background") or None,
)
tracks_figure.main(background, tracks, size, out.png)
