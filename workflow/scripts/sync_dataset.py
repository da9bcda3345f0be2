"""Rule adapter: one clock mapping per camera from the pairwise syncs (webcam3d.sync.main_dataset)."""
import logging
from pathlib import Path

from webcam3d import sync

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
cams = snakemake.params.cameras
by_cam = {Path(p).parent.name: p for p in snakemake.input.cameras}
sync.main_dataset(list(snakemake.input.pairs), by_cam, cams, snakemake.output.json, snakemake.params.max_residual_frames,
                  snakemake.params.cycle_tol_frames)
