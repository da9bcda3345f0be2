"""Rule adapter: track one camera's moving objects (or load its supplied tracks)."""
import logging

from webcam3d import tracking

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
out = snakemake.output
tracking.main(
    snakemake.params.conf, snakemake.params.camera, out.tracks, out.info, out.png, progress=False, threads=snakemake.threads,
    background=snakemake.input.get("background") or None,
)
