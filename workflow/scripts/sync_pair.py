"""Rule adapter: synchronise one camera pair from its tracks (webcam3d.sync.main_pair)."""
import logging

from webcam3d import sync

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
i, o = snakemake.input, snakemake.output
sync.main_pair(
    snakemake.params.conf, i.tracks_a, i.tracks_b, i.camera_a, i.camera_b, i.get("verified"), o.json, o.png,
    names=tuple(snakemake.params.cams), calib_a=i.get("calib_a"), calib_b=i.get("calib_b"),
    use_calibration=snakemake.params.use_calibration, calib_two_view=i.get("calib_two_view"),
    use_two_view=snakemake.params.use_two_view, verified_matches=i.get("verified_matches"),
)
