"""Evaluation of pipeline outputs against ground truth."""
