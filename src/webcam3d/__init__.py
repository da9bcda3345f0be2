"""webcam3d: cameras, synchronisation, static structure and object trajectories from webcam videos."""

__version__ = "0.1.0"
