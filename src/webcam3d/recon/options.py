"""Options of a reconstruction (`ReconOptions`, one per setting), its result and the reason
it could not start."""

from __future__ import annotations

from dataclasses import dataclass, field

from webcam3d.recon.graph import BAOptions
from webcam3d.recon.factors import Robust
from webcam3d.recon.problem import State

SETTINGS = {
    # name: (use static, use dynamic, optimise sync)
    "SO": (True, False, False),
    "DO": (False, True, True),
    "SD_un": (True, True, False),
    "SD_sc": (True, True, True),
}


class InitError(RuntimeError):
    """Nothing could be initialised; the message is the reason."""


@dataclass(frozen=True)
class ReconOptions:
    setting: str = "SD_sc"
    estimator: str = "magsac"
    knot_spacing_s: float = 0.5
    gap_split_s: float = 3.0  # split a trajectory where no two cameras see it for this long
    interp_max_gap_s: float = 0.25  # interpolate 2D tracks only across gaps this short
    motion_sigma_rel: float = 0.02  # motion prior sigma, fraction of the mean camera-scene distance
    init_thr_px: float = 2.0  # essential / PnP inlier threshold
    outlier_px: float = 4.0  # observations above this after BA are rejected
    min_init_corr: int = 15
    min_register: int = 12
    ba_rounds: int = 3
    max_iterations: int = 30
    local_iterations: int = 5  # LM iteration cap of the intermediate BAs (after each registration)
    rel_tol: float = 1e-3  # intermediate BAs stop when a step lowers the error by less than this fraction
    final_rel_tol: float = 1e-5  # the final BA rounds of SO (focal and depth trade off along a flat valley)
    final_rel_tol_dynamic: float = 1e-3  # ... of settings with trajectories (a tighter tolerance lets the focal drift along the trajectories' valley)
    final_max_iterations: int = 100
    final_work: float = 0.5  # work budget of each final BA round (graph.BAOptions.max_work, million row-iterations)
    max_obs_per_span: int = 8
    sigma_px: float = 1.0
    loss: str = "huber"
    loss_scale: float = 2.0
    f_prior_rel: float = 0.2
    f_prior_from_calibration: bool = True  # focal prior sigma from the calibration's f_std (x inflation) where it gives one
    f_prior_inflation: float = 2.0
    k_prior: float = 0.2
    pp_prior_px: float = 0.0
    init_fit_tol: float = 1.25  # relative-pose hypotheses within this factor of the best Sampson median compete
    ambiguity_cheirality_margin: float = 0.05  # ... and as many points in front (within this fraction): ambiguous
    object_min_inlier_frac: float = 0.9  # an associated object with fewer observations within outlier_px is dropped
    object_max_median_px: float = 1.0  # ... or with a larger median error (and > 2 x the median of all objects)
    ambiguity_fit_margin: float = 0.05  # both grown to the end; one wins if its fit_score is this much smaller
    sanity_max_e_cp_px: float = 10.0  # mean control-point error above this: failed
    sanity_max_e_traj_px: float = 5.0  # median trajectory reprojection error above this: failed
    sanity_min_front: float = 0.9  # fraction of structure in front of the cameras that see it, below: failed
    sanity_max_scene_baseline: float = 1.0e4  # median scene distance / largest baseline above this: failed
    sanity_max_focal_sigmas: float = 4.0  # a focal this many prior sigmas from its calibration: unreliable
    sanity_max_tdir_sigma_deg: float = 3.0  # translation-direction 1-sigma (BA marginals) above this: pose not determined, unreliable
    sanity_max_focal_sigma_rel: float = 0.075  # focal 1-sigma (BA marginals, fraction) above this: focal not determined, unreliable
    optimise_sync: bool | None = None  # None: as the setting says
    plane_prior: bool = True  # SD settings: trajectory plane parallel/perpendicular to dominant static planes; SO, DO: focal observability probe
    plane_prior_sigma_deg: float = 1.0  # how far ground and walls are believed to be from level / plumb
    plane_prior_max_dev_deg: float = 15.0  # a static plane this close to parallel (perpendicular) is taken as such
    plane_prior_thr_rel: float = 0.005  # plane inlier threshold, fraction of the scene distance
    plane_prior_step: float = 0.05  # first focal probe step (relative)
    plane_prior_max_iter: int = 4  # probe rounds of the focal search
    plane_prior_work: float = 0.2  # work budget of each probe BA (million row-iterations)
    plane_prior_probe_obs_per_span: int = 3  # trajectory observations per camera and knot span in the probe BAs
    plane_prior_max_residual_deg: float = 2.0  # relation still violated by more after the search: not met (state kept, unreliable)
    plane_prior_max_change: float = 0.4  # the focal search goes at most this far (log-relative) from the BA's focal
    plane_prior_stop_change: float = 0.6  # ... and stops at once (not met) when the probes predict a minimiser beyond this
    plane_prior_max_sigma_rel: float = 0.05  # focal 1-sigma after the search above this: unreliable (prior not decisive)
    plane_prior_min_cost_rise: float = 0.01  # BA cost rising less (of itself) over +-10 % focal (curvature): flat valley, focal unobservable
    plane_prior_min_aspect: float = 0.2  # trajectories whose cross-line spread is below this fraction of their length: collinear, no plane
    seed: int = 0

    @property
    def flags(self) -> tuple[bool, bool, bool]:
        if self.setting not in SETTINGS:
            raise ValueError(f"unknown setting {self.setting!r} (one of {list(SETTINGS)})")
        s, d, y = SETTINGS[self.setting]
        return s, d, y if self.optimise_sync is None else self.optimise_sync

    def ba(self, **kw) -> BAOptions:
        s, d, y = self.flags
        base = dict(use_static=s, use_dynamic=d, optimise_sync=y, robust=Robust(self.sigma_px, self.loss, self.loss_scale),
                    f_prior_rel=self.f_prior_rel, f_prior_from_calibration=self.f_prior_from_calibration,
                    f_prior_inflation=self.f_prior_inflation, k_prior=self.k_prior, pp_prior_px=self.pp_prior_px,
                    max_iterations=self.max_iterations, rel_tol=self.rel_tol, max_obs_per_span=self.max_obs_per_span)
        base.update(kw)
        return BAOptions(**base)


@dataclass
class Result:
    """A reconstruction: its state, the record of how it was made (`info`) and the control
    points triangulated from it ({point_id: X [3]}, filled by the control-point error e_cp)."""

    state: State
    info: dict = field(default_factory=dict)
    control_points: dict = field(default_factory=dict)

