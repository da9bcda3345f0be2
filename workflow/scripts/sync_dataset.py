"""Rule adapter: one clock mapping per camera from the pairwise syncs (webcam3d.sync.main_dataset)."""
import logging
from pathlib import Path

from webcam3d import sync
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
cams = snakemake.params.cameras
by_cam = {Path(p).parent.name: p for p in snakemake.input.cameras}
sync.main_dataset(list(snakemake.input.pairs), by_cam, cams, snakemake.output.json, snakemake.params.max_residual_frames,
                  snakemake.params.cycle_tol_frames)
