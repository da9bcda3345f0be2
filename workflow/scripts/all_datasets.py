"""Rule adapter: the all-datasets tables."""
import logging

from webcam3d import summary

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(message)s")
summary.write_all_datasets(snakemake.input.datasets, snakemake.output[0])
