"""Synchronisation estimates against the ground-truth clocks (gt_sync's (alpha, beta) per
camera on the reference clock)."""

from __future__ import annotations

from typing import Any


def pair_sync_truth(gts: dict[str, tuple[float, float]], a: str, b: str) -> tuple[float | None, float | None]:
    """Ground truth of camera b on camera a's clock, (alpha_b, beta_b): frame j of b is at
    t = alpha_b * j + beta_b (s); (None, None) unless both cameras have ground truth."""
    ga, gb = gts.get(a), gts.get(b)
    g_ratio = gb[0] if ga and gb else None
    g_off = gb[1] - ga[1] if ga and gb else None
    return g_ratio, g_off


def beta_error_s(beta: Any, g_off: float | None) -> float | None:
    """|beta - true beta| in seconds; None without a numeric estimate or ground truth."""
    return abs(beta - g_off) if isinstance(beta, (int, float)) and g_off is not None else None


def camera_sync_errors(est: dict, truth: tuple[float, float], fps: dict[str, float]) -> tuple[float, float]:
    """(beta error in frames of the fastest camera in fps, alpha error in %) of one camera's
    estimate est (alpha, beta) against its true (alpha, beta) on the reference clock."""
    a_gt, b_gt = truth
    faster = max(fps.values()) if fps else 1.0
    return abs(est["beta"] - b_gt) * faster, 100 * abs(est["alpha"] - a_gt) / a_gt
