"""Rule adapter: generate one synthetic twin (webcam3d.synth)."""
import logging
from pathlib import Path

from webcam3d.synth import generate_twin
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
one_line_input_errors()
p = snakemake.params
manifest = generate_twin(p.twin, Path(snakemake.output.manifest).parent, seed=p.seed, duration=p.duration)
logging.info("twin %s: %s", p.twin, {k: manifest[k] for k in manifest if k != "objects"})
