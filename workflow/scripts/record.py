"""Rule `record`: one stream URL -> recordings/{name}/ (webcam3d.record)."""

import logging
import shutil
from pathlib import Path

from webcam3d.record import RecordConf, record

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
e = snakemake.params.entry
conf = RecordConf(
    duration_s=e["duration"],
    segment_s=e.get("segment", 300.0),
    fps=e.get("fps"),
    reconnect_wait_s=e.get("reconnect_wait", 1.0),
)
out = record(e["url"], Path(snakemake.output[0]).parent, conf)
shutil.copy(out / "recording.json", snakemake.output[0])
