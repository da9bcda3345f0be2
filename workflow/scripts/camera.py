"""Rule adapter: one camera's facts (camera.json: size, fps, frames, duration, images)."""
import logging

from webcam3d import frames, io
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
cam = snakemake.params.camera
info = frames.camera_facts(cam)
io.write_json(info | {"camera": snakemake.wildcards.cam, "source": cam.get("video") or cam["tracks"]}, snakemake.output.camera)
