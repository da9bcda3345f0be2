"""How much a time offset moves the associated points off their epipolar lines: the diagnostic
that a failure reason quotes when the score curve cannot fix the offset."""

from __future__ import annotations

import numpy as np

from webcam3d.sync.associate import _associate
from webcam3d.sync.conf import SyncConf
from webcam3d.sync.parallax import parallax_F
from webcam3d.sync.samples import Samples, Segment

Array = np.ndarray


def epipolar_motion(sa: Samples, segs_b: list[Segment], rate: float, offset: float, F: Array,
                    conf: SyncConf) -> dict:
    """How much the time offset moves points off their epipolar lines, at a candidate mapping.

    Each sample of a is associated with its best segment of b under F (inliers within inlier_px);
    for those, the velocity of b's spline at the mapped time is split into the component across
    the epipolar line F x_a (the only one an epipolar score can see: an offset error dt moves the
    point |v_across| dt off its line) and the one along it. Objects moving parallel to the
    baseline stay on their epipolar lines: no F, however good, fixes the offset. Returns n
    (associated inlier samples), median speed along / across (px/s), across_share (median
    |v_across| / |v|) and across_rms (px/s): a 1 s offset error moves points by across_rms px in
    rms. NaN when nothing is associated."""
    i, k, xb, d = _associate(sa, segs_b, rate, offset, F, "F")
    m = d < conf.inlier_px
    out = dict(n=int(m.sum()), along_px_s=float("nan"), across_px_s=float("nan"), across_share=float("nan"),
               across_rms_px_s=float("nan"))
    if m.sum() < 8:
        return out
    i, k = i[m], k[m]
    tb = rate * sa.t[i] + offset
    v = np.empty((len(i), 2))
    for kk in np.unique(k):
        q = k == kk
        v[q] = segs_b[kk].spline.derivative()(tb[q])
    ln = np.column_stack([sa.xy[i], np.ones(len(i))]) @ F.T  # epipolar lines in b
    n = ln[:, :2] / np.maximum(np.linalg.norm(ln[:, :2], axis=1, keepdims=True), 1e-300)
    across = np.abs(np.sum(v * n, axis=1))
    speed = np.linalg.norm(v, axis=1)
    along = np.sqrt(np.maximum(speed**2 - across**2, 0.0))
    return dict(n=int(len(i)), along_px_s=float(np.median(along)), across_px_s=float(np.median(across)),
                across_share=float(np.median(across / np.maximum(speed, 1e-9))),
                across_rms_px_s=float(np.sqrt(np.mean(across**2))))


def _motion_note(searches: dict, sa: Samples, segs_b: list[Segment], rate: float, F: Array | None,
                 H_static: Array | None, conf: SyncConf, fps_fast: float) -> tuple[dict, str]:
    """epipolar_motion at the best peak of the most trusted epipolar model searched (static F,
    plane + parallax, trajectory F), and a sentence for a failure reason: how far a one-frame
    offset error moves the associated points off their epipolar lines. ({} , "") when no
    epipolar model was searched."""
    for kk in ("static", "P", "F"):
        sv = searches.get(kk)
        if sv is None or sv.get("M") is None or not np.isfinite(sv.get("offset_s", np.nan)):
            continue
        Fm = F if kk == "static" else (parallax_F(sv["M"], H_static) if kk == "P" else sv["M"])
        if Fm is None:
            continue
        em = epipolar_motion(sa, segs_b, rate, sv["offset_s"], np.asarray(Fm, float), conf) | {"model": kk}
        if not np.isfinite(em["across_px_s"]):
            continue
        px = em["across_rms_px_s"] / fps_fast
        head = "objects move mostly along their epipolar lines" if em["across_share"] < 0.25 else "epipolar motion"
        return em, (f"; {head} ({kk} at {sv['offset_s']:.2f} s, {em['n']} samples): median speed "
                    f"{em['along_px_s']:.1f} px/s along vs {em['across_px_s']:.2f} px/s across, so a one-frame offset "
                    f"error moves points {px:.3f} px (rms) off their lines (inlier threshold {conf.inlier_px} px)")
    return {}, ""
