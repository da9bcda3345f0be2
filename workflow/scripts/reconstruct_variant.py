"""Rule adapter: reconstruct one variant {init}-{estimator}-{setting} of a dataset."""
import logging

from webcam3d.recon import main as recon

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
p = snakemake.params
recon.main(p.conf, p.entry, p.ds_dir, p.variant, snakemake.output[0])
