"""Rule adapter: synchronise one camera pair from its tracks (webcam3d.sync.main_pair)."""
import logging

from webcam3d import sync

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
i, o = snakemake.input, snakemake.output
conf = {k: v for k, v in snakemake.params.conf.items() if k not in ("static_F", "max_residual_frames")}
sync.main_pair(
    conf, i.tracks_a, i.tracks_b, i.camera_a, i.camera_b, i.get("verified"), o.json, o.png,
    names=tuple(snakemake.params.cams),
)
