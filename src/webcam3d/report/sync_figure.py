"""The sync figure of one camera pair (sync.png): the score curve against the offset and the
associated tracks after synchronisation with their residuals."""

from __future__ import annotations

import numpy as np
import pandas as pd

from webcam3d.geometry import apply_homography, sampson_distance
from webcam3d.sync.scoring import model_distance


def plot_pair(rec: dict, tracks_a: pd.DataFrame, tracks_b: pd.DataFrame, path) -> None:
    """PNG: score against offset (the peak should be obvious) and associated tracks after sync.

    Middle: associated tracks in a's image (with b's tracks transferred by H when the model is
    H). Bottom: residual of the raw track points after sync (b's frames mapped to a's clock, a's
    track interpolated there) against time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(3, 1, figsize=(10, 11), constrained_layout=True, height_ratios=[1, 1.6, 1])
    sc = rec.get("score_curve") or {}
    o, s = np.asarray(sc.get("offset_s", []), float), np.asarray(sc.get("score", []), float)
    ax = axs[0]
    if len(o):
        ax.plot(o, s, lw=0.8, color="k")
    if rec.get("status") == "ok":
        ax.axvline(rec["offset_s"], color="r", lw=0.8, ls="--", label=f"offset {rec['offset_s']:.3f} s")
        ax.legend(loc="upper right")
    ax.set_xlabel(f"offset (s): tau_{rec.get('camera_b')} = rate * tau_{rec.get('camera_a')} + offset")
    ax.set_ylabel(f"support ({rec.get('model', 'F')})")
    title = f"{rec.get('camera_a')}__{rec.get('camera_b')}: {rec.get('status')}"
    if rec.get("status") == "ok":
        title += f"  frame_b = {rec['a']:.6f} frame_a + {rec['b']:.3f} (±{rec.get('sigma_b', float('nan')):.3f})"
    else:
        title += f"  ({rec.get('reason', '')[:90]})"
    ax.set_title(title, fontsize=9)
    if rec.get("status") == "ok" and rec.get("track_pairs"):
        cmap = plt.get_cmap("tab10")
        H = np.asarray(rec["H"], float) if rec.get("H") is not None else None
        F = np.asarray(rec["F"], float) if rec.get("F") is not None else None
        for n, p in enumerate(rec["track_pairs"][:10]):
            ga = tracks_a[tracks_a.track_id == p["track_a"]].sort_values("frame")
            gb = tracks_b[tracks_b.track_id == p["track_b"]].sort_values("frame")
            fa_of_b = (gb.frame.to_numpy(float) - rec["b"]) / rec["a"]  # b's frames on a's frame axis
            m = (fa_of_b >= ga.frame.min()) & (fa_of_b <= ga.frame.max())
            if m.sum() < 2:
                continue
            xa = np.column_stack([np.interp(fa_of_b[m], ga.frame, ga[c]) for c in ("x", "y")])
            xb = gb[["x", "y"]].to_numpy(float)[m]
            col = cmap(n % 10)
            axs[1].plot(ga.x, ga.y, "-", color=col, lw=1.5)
            if H is not None:  # b's track transferred into a's image: must lie on a's track
                xt = apply_homography(np.linalg.inv(H), gb[["x", "y"]].to_numpy(float))
                axs[1].plot(xt[:, 0], xt[:, 1], ":", color="k", lw=1.0)
            # residual after sync: a's track interpolated at b's mapped times (raw, unsmoothed points)
            d = model_distance("H", H, xa, xb) if H is not None else sampson_distance(F, xa, xb)
            axs[2].plot(fa_of_b[m] / rec["fps_a"], d, ".", ms=2, color=col)
        axs[1].invert_yaxis()
        axs[1].set_aspect("equal", adjustable="datalim")
        axs[1].set_title(
            f"associated tracks in {rec.get('camera_a')} (colour)"
            + (f"; {rec.get('camera_b')} transferred by H (black dotted)" if H is not None else ""),
            fontsize=9,
        )
        axs[2].set_ylim(0, 3 * rec["conf"]["inlier_px"])
        axs[2].set_ylabel("residual after sync (px)")
        axs[2].set_xlabel(f"time on {rec.get('camera_a')}'s clock (s)")
        axs[2].set_title("epipolar (Sampson) or transfer residual of the raw track points", fontsize=9)
    else:
        for ax in axs[1:]:
            ax.text(0.5, 0.5, "no associated tracks", ha="center", va="center", transform=ax.transAxes)
    fig.savefig(path, dpi=80)
    plt.close(fig)
