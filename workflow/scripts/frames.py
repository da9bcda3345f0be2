"""Rule adapter: sample a camera's video frames and write its background."""
import logging

from webcam3d import frames, io, schemas
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
out = snakemake.output
table, background, _ = frames.sample_video(snakemake.input.video, frames.FramesConf.from_dict(snakemake.params.conf), snakemake.params.camera.get("fps"))
io.write_table(table, out.frames, schemas.FRAMES)
io.write_image(background, out.background)
