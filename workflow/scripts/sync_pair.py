"""Rule adapter: synchronise one camera pair from its tracks (webcam3d.sync.main_pair) and draw
its figure (webcam3d.report.sync_figure)."""
import logging

from webcam3d import sync
from webcam3d.report import sync_figure
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
i, o, params = snakemake.input, snakemake.output, snakemake.params
inputs = sync.PairInputs(
    i.tracks_a, i.tracks_b, i.camera_a, i.camera_b, verified=i.get("verified"),
    verified_matches=i.get("verified_matches"), calib_a=i.get("calib_a"), calib_b=i.get("calib_b"),
    calib_two_view=i.get("calib_two_view"), use_calibration=params.use_calibration, use_two_view=params.use_two_view,
    tracks_only=tuple(params.tracks_only),
)
rec, tracks_a, tracks_b = sync.main_pair(params.conf, inputs, o.json, names=tuple(params.cams))
sync_figure.plot_pair(rec, tracks_a, tracks_b, o.png)
