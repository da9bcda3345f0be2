"""Rule `record`: one `recordings:` entry -> recordings/{name}/ (webcam3d.app.record); a
recording that is not ok fails the rule with one line naming it."""

import logging
import os
import shutil
import sys
from pathlib import Path

from webcam3d.app.record import record_entry
from webcam3d.io import InputError
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(levelname)s %(message)s")
one_line_input_errors()
out = Path(snakemake.output[0])
try:
    record_entry(snakemake.wildcards.name, snakemake.params.entry, out.parent, os.environ)
except (InputError, OSError) as exc:
    logging.error("%s", exc)
    sys.exit(f"webcam3d: {exc}")
shutil.copy(out.parent / "recording.json", out)
