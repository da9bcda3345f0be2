"""Self-calibration: single view (lines, vanishing points) and two views (F + two division distortions)."""
