"""Settings of the synchronisation stage (config section `sync:`)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class SyncConf:
    """Synchronisation settings (config section `sync:`)."""

    search_range_s: float = 180.0  # offsets searched: |offset| <= this (s)
    coarse_step_s: float = 0.2  # grid step of the coarse offset search (s)
    fine_step_s: float = 0.02  # grid step around each peak (s)
    fine_coarsen: int = 1  # fine search: first every fine_coarsen-th step, then fine_step_s around its best (1: every step)
    sample_hz: float = 10.0  # samples per second of camera a's tracks
    coarse_max_samples: int = 500  # samples of a used on the coarse grid (even subset)
    fine_max_samples: int = 2500  # samples of a used by the fine search (even subset)
    smooth_s: float = 0.1  # time scale of the smoothing splines (s)
    max_gap_s: float = 1.0  # split tracks at gaps longer than this (s)
    min_track_s: float = 1.0  # drop track segments shorter than this (s)
    inlier_px: float = 3.0  # epipolar inlier threshold (Sampson, px) for fine search and refinement
    coarse_inlier_px: float = 8.0  # threshold on the coarse grid (misalignment up to step/2)
    cell_px: float = 10.0  # size of the cells counted by the support score (px)
    score: str = "pairs"  # support score: "pairs" (cells of consistent track pairs) or "cells" (all inlier cells)
    score_pair_ratio: float = 0.5  # "pairs": a segment pair counts when this share of its overlapping samples are inliers
    score_pair_min: int = 5  # "pairs": ... and at least this many inlier samples
    max_points: int = 600  # correspondences per MAGSAC++ run (random subset beyond), fine search
    ransac_iters: int = 400  # MAGSAC++ iterations per offset, fine search
    coarse_max_points: int = 250  # the same on the coarse grid
    coarse_ransac_iters: int = 150
    n_peaks: int = 5  # coarse peaks searched again on the fine grid
    peak_nms_s: float = 1.0  # peaks closer than this are one peak
    min_peak_ratio: float = 1.3  # best peak / second peak (fine scores), else ambiguous
    min_peak_ratio_trajectory: float = 2.0  # the same for models fitted to the trajectories (F, H; P's epipole)
    models: tuple[str, ...] = ("F", "H")  # trajectory-only models tried when no static F (H: planar motion)
    stop_at_good_model: bool = True  # trajectory models searched H first; a good (distinct) peak ends the search
    pair_hyp_multiplicity: float = 2.0  # candidates per sample of a above which track-pair H hypotheses are added
    pair_hyp_max: int = 40  # track-pair hypotheses per offset (half on the coarse grid)
    parallax: bool = True  # plane + parallax model F = [e_b]_x H when a static homography H is given
    parallax_hyp: int = 12  # epipole hypotheses (best candidate track pairs) scored per offset, coarse grid
    parallax_hyp_fine: int = 4  # the same on the fine grids around the peaks
    parallax_coarse_samples: int = 500  # samples of a used by the coarse search of the plane + parallax model (a candidate pair needs 2 score_pair_min samples)
    parallax_fine_samples: int = 1000  # samples of a used by the fine search of the plane + parallax model
    parallax_fine_peaks: int = 3  # plane + parallax: coarse peaks searched again on the fine grid (best and rivals)
    peak_hill_share: float = 0.8  # plane + parallax: the best peak's hill is where the coarse score >= this share
    max_hill_s: float = 8.0  # plane + parallax: a hill wider than this (s) is a flat score curve: ambiguous
    static_H_px: float = 2.0  # inlier threshold of the static homography fitted to the verified matches (px)
    static_H_min_inliers: int = 30  # static matches a homography must explain to be used
    check_static: bool = True  # vet a good static F: trajectory models fitted at its peak must not explain far more
    static_min_share: float = 0.25  # static F support must reach this share of the trajectory model's
    min_support: int = 20  # distinct cells with inliers at the best offset, else failed
    refine_iters: int = 4  # alternations of re-association and least squares per refinement
    refine_rounds: int = 4  # refinements on the associated track pairs, until they no longer change
    refine_max_samples: int = 4000  # correspondences used per refinement step (even subset)
    refine_rate: bool = True  # refine the rate (alpha ratio) jointly with the offset
    max_rate_change: float = 0.01  # a refined rate further than this from nominal (relative) fails the pair
    rate_hold_z: float = 3.0  # a refined rate within this many sigmas of nominal is held at nominal (0: never)
    min_pair_inliers: int = 20  # inlier samples (sample_hz) for a track pair to be reported as associated
    min_pair_ratio: float = 0.8  # inlier fraction of a track pair's overlapping samples
    pair_median_sigmas: float = 3.0  # a pair's median residual must be below this many fit sigmas
    candidates: bool = True  # an ambiguous pair is still refined at its best peak: a candidate for the cycle check of >2 cameras
    seed: int = 0  # seed of every random choice (point subsets, MAGSAC++, track-pair hypotheses)

    @classmethod
    def from_dict(cls, d: dict | None) -> "SyncConf":
        d = dict(d or {})
        known = {k: v for k, v in d.items() if k in cls.__dataclass_fields__}
        if "models" in known:
            known["models"] = tuple(known["models"])
        return cls(**known)
