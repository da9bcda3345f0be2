"""webcam3d.recon.graph.build_graph edge cases."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from test_plane_prior import degenerate_scene  # noqa: E402

from webcam3d.recon.ba import optimise  # noqa: E402
from webcam3d.recon.graph import build_graph  # noqa: E402
from webcam3d.recon.sfm import ReconOptions  # noqa: E402


def test_graph_without_any_static_row_left_builds_and_optimises():
    """Every static observation flagged an outlier (as can happen to a rival start): the
    graph has no static factor instead of an IndexError, and the trajectories still optimise."""
    _, problem, state, gauge = degenerate_scene()
    state.static_inlier = np.zeros(len(problem.static), bool)
    opts = ReconOptions(setting="SD_un").ba(motion_sigma=1.0)
    G = build_graph(problem, state, opts, gauge)
    assert len(G.static_factors) == 0 and len(G.dynamic_factors) > 0
    new, info = optimise(problem, state, opts, gauge)
    assert np.isfinite(info["error_after"])
