"""Rule adapter: one dataset's facts (dataset.json)."""
import logging
from pathlib import Path

from webcam3d import io
from webcam3d.report import summary
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
infos = {Path(p).parent.name: io.read_json(p) for p in snakemake.input.cameras}
manifest = io.read_json(snakemake.input.manifest[0]) if snakemake.input.manifest else None
rec = summary.dataset_record(snakemake.wildcards.ds, snakemake.params.entry, infos, manifest)
io.write_json(rec, snakemake.output[0])
