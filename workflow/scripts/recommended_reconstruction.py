"""Rule adapter: copy the recommended variant (rule without ground truth) to reconstruction/."""
import logging

from webcam3d.recon import main as recon

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
recon.choose_recommended(snakemake.input.variants, snakemake.output[0])
