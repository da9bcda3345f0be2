"""Rule `record`: one stream URL -> recordings/{name}/ (webcam3d.record)."""

import logging

from webcam3d.record import RecordConf, record

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
e = snakemake.params.entry
conf = RecordConf(
    duration_s=e["duration"],
    segment_s=e.get("segment", 300.0),
    fps=e.get("fps"),
    reconnect_wait_s=e.get("reconnect_wait", 1.0),
)
record(e["url"], snakemake.output[0], conf)
