"""Tests of webcam3d.synth, one file per module (test_<module>.py)."""
