"""Rule adapter: reconstruct one variant {init}-{estimator}-{setting} of a dataset, with the
ground-truth errors added to its metrics where the dataset has ground truth."""
import logging

from webcam3d.evaluation import reconstruction as evaluation
from webcam3d.recon import main as recon
from webcam3d.app.rule_errors import one_line_input_errors

logging.basicConfig(filename=snakemake.log[0], level=logging.INFO, format="%(asctime)s %(name)s %(message)s")
one_line_input_errors()
p = snakemake.params
problem, result, metrics = recon.reconstruct_variant(p.conf, p.entry, p.ds_dir, p.variant)
gt = evaluation.read_ground_truth(p.entry.get("ground_truth"))
metrics = evaluation.add_ground_truth(metrics, problem, result, gt)
recon.write_variant(snakemake.output[0], problem, result, metrics)
