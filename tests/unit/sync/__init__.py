"""Tests of webcam3d.sync, one file per module (test_<module>.py)."""
