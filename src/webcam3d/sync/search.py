"""Search of the offset for one model: a coarse score curve over the whole range, then a fine
search around its best peaks; the best fine peak and its nearest rival outside peak_nms_s."""

from __future__ import annotations

import time

import numpy as np

from webcam3d.sync.conf import SyncConf
from webcam3d.sync.parallax import score_offsets_parallax
from webcam3d.sync.samples import Samples, Segment, subsample
from webcam3d.sync.scoring import score_offsets

Array = np.ndarray


def _peaks(offsets: Array, scores: Array, n: int, nms: float) -> list[int]:
    """Indices of the n highest positive scores, each more than nms (s) from the higher ones."""
    order = np.argsort(-scores, kind="stable")
    keep: list[int] = []
    for j in order:
        if scores[j] <= 0 or len(keep) >= n:
            break
        if all(abs(offsets[j] - offsets[k]) > nms for k in keep):
            keep.append(int(j))
    return keep


def _hill_peaks(offs: Array, sc: Array, conf: SyncConf) -> tuple[list[int], float]:
    """Coarse peaks of the plane + parallax curve sc and the width (s) of the best peak's hill.

    Slow objects make one broad hill of support around the true offset; its flanks are not
    alternative offsets: rivals are peaks outside the hill (the contiguous offsets around the best
    with >= peak_hill_share of its coarse score)."""
    jb = int(np.argmax(sc))
    on = sc >= conf.peak_hill_share * sc[jb]
    lo_, hi_ = jb, jb
    while lo_ > 0 and on[lo_ - 1]:
        lo_ -= 1
    while hi_ < len(sc) - 1 and on[hi_ + 1]:
        hi_ += 1
    hill_s = float(offs[hi_] - offs[lo_])
    rest = sc.copy()
    rest[lo_:hi_ + 1] = 0.0
    peaks = [jb] + _peaks(offs, rest, conf.n_peaks - 1, conf.peak_nms_s)
    # a flat curve fails whatever the fine scores: best and first rival only
    peaks = peaks[:2] if hill_s > conf.max_hill_s else peaks[:conf.parallax_fine_peaks]
    return peaks, hill_s


def _search(sa_c: Samples, sa: Samples, segs_b: list[Segment], offs: Array, rate: float, conf: SyncConf,
            F: Array | None, rng: np.random.Generator, kind: str, H: Array | None = None) -> dict:
    """Coarse score curve over offs, then a fine search around the best peaks (kind "P": plane +
    parallax with the static homography H, score_offsets_parallax)."""
    def score(smp, o, thr, coarse):
        if kind == "P":
            return score_offsets_parallax(smp, segs_b, o, rate, thr, conf, H,
                                          conf.parallax_hyp if coarse else conf.parallax_hyp_fine)
        return score_offsets(smp, segs_b, o, rate, thr, conf, F, rng, kind, coarse=coarse)

    c0 = time.process_time()
    sc, _ = score(sa_c, offs, conf.coarse_inlier_px, True)
    c1 = time.process_time()
    hill_s = float("nan")
    if kind == "P":
        sa = subsample(sa, conf.parallax_fine_samples)
        peaks, hill_s = _hill_peaks(offs, sc, conf)
    else:
        peaks = _peaks(offs, sc, conf.n_peaks, conf.peak_nms_s)
    fine = []
    for j in peaks:
        # two stages: fine_coarsen x fine_step_s over +-1.5 coarse steps, then fine_step_s around the best
        st = conf.fine_step_s * max(int(conf.fine_coarsen), 1)
        o = offs[j] + np.arange(-1.5 * conf.coarse_step_s, 1.5 * conf.coarse_step_s + 1e-9, st)
        s2, Ms = score(sa, o, conf.inlier_px, False)
        b = int(np.argmax(s2))
        if st > conf.fine_step_s:
            h = int(round(st / conf.fine_step_s)) - 1
            o3 = o[b] + np.arange(-h, h + 1) * conf.fine_step_s  # an even grid (the vectorised scores need one)
            s3, M3 = score(sa, o3, conf.inlier_px, False)
            o, s2, Ms = np.r_[o, o3], np.r_[s2, s3], list(Ms) + list(M3)
            b = int(np.argmax(s2))
        fine.append((float(s2[b]), float(o[b]), Ms[b]))
    fine.sort(key=lambda x: -x[0])
    if not fine:
        fine = [(0.0, float("nan"), None)]
    # a rival's fine search can climb the flank of the best peak (its window ends next to it):
    # peaks closer than peak_nms_s after the fine search are one peak, as before it
    rivals = [f for f in fine[1:] if not abs(f[1] - fine[0][1]) <= conf.peak_nms_s]
    second = rivals[0] if rivals else (0.0, float("nan"), None)
    return dict(
        coarse=sc,
        peak_score=fine[0][0],
        offset_s=fine[0][1],
        M=fine[0][2],
        second_peak_score=second[0],
        second_offset_s=second[1],
        peak_ratio=fine[0][0] / max(second[0], 1.0),
        coarse_peaks_s=[float(offs[j]) for j in peaks],
        hill_width_s=hill_s,
        cpu_s=dict(coarse=c1 - c0, fine=time.process_time() - c1),
    )
