"""The ground-plane prior on the focal: a search along the family of equally fitting
reconstructions (webcam3d.recon.family) for the member whose trajectory plane is parallel or
perpendicular to the dominant static planes (webcam3d.recon.planes), and, without such a
relation, a probe of whether the BA cost determines the focal at all."""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace

import numpy as np

from webcam3d.recon import family, planes
from webcam3d.recon.ba import optimise
from webcam3d.recon.graph import BAOptions
from webcam3d.recon.options import ReconOptions
from webcam3d.recon.problem import Problem, State
from webcam3d.recon.structure import scene_scale

log = logging.getLogger(__name__)
Array = np.ndarray


def probe_cost_rise(x: Array, E: Array, sigma: float, max_ratio: float = 1e3, centre_is_minimum: bool = False,
                    min_tol: float = 0.01) -> tuple[float, int]:
    """Relative rise of the BA cost over a 10 % focal change, from probe BAs at log-focal
    offsets x (shape (3,), the middle one 0) with final costs E (shape (3,)).

    A probe whose cost exceeds max_ratio times the middle one diverged (its start, moved along
    the focal family, did not converge) and says nothing about the valley: it is dropped, and
    the rise comes from the other side alone, (E_s - E_0) / E_0 * (0.1 / s)^2, which equals the
    parabola's for a minimum at 0. Returns (rise, number of diverged probes); rise is nan when
    both sides diverged (observability unknown).

    centre_is_minimum (static only: the middle probe is the converged free-focal BA on the same
    observations): a parabola through the three probes whose minimum lies more than min_tol
    of E_mid below E_mid contradicts that; the costlier side probe then converged into another
    basin and is dropped like a diverged one."""
    x, E = np.asarray(x, float), np.asarray(E, float)
    mid = int(np.argmin(np.abs(x)))
    ok = np.isfinite(E) & (E <= max_ratio * E[mid])
    if centre_is_minimum and ok.all() and len(x) == 3:
        a, b, c = np.polyfit(x, E, 2)
        lowest = c - b * b / (4 * a) if a > 0 else -np.inf
        if lowest < (1 - min_tol) * E[mid]:
            side = [i for i in range(len(x)) if i != mid]
            ok[max(side, key=lambda i: E[i])] = False
    n_diverged = int((~ok).sum())
    if ok.all():
        _, _, fit = planes.combine(x, E, None, sigma)
        return float(0.5 * fit["cost_curvature"] * 0.1**2 / max(E.min(), 1e-12)), 0
    side = [i for i in range(len(x)) if i != mid and ok[i]]
    if not ok[mid] or not side:
        return float("nan"), n_diverged
    i = side[0]
    return float((E[i] - E[mid]) / max(E[mid], 1e-12) * (0.1 / abs(x[i])) ** 2), n_diverged



@dataclass
class _Probes:
    """BAs along the focal family of the gauge's anchor camera. A probe moves a start state to
    the member with focal f (family.transfer) and polishes it by a BA with that focal held
    (everything else free, outlier flags kept). `samples`: {focal: (state, BA cost, deviation
    from the relation [K] rad or None)}."""

    problem: Problem
    gauge: tuple[int, int, float]
    bo: BAOptions  # the final BA
    bo_probe: BAOptions  # the probe BAs
    rel: planes.PlaneRelation | None
    samples: dict[float, tuple[State, float, Array | None]] = field(default_factory=dict)

    def at(self, f: float, start: State, rel_sigma: float = 1e-5, final: bool = False) -> tuple[State, float, Array | None]:
        cam = self.gauge[0]
        st, _ = family.transfer(start, cam, f, self.gauge[1], self.gauge[2])
        new, inf = optimise(self.problem, st, replace(self.bo if final else self.bo_probe, hold_focal=((cam, f, rel_sigma),)),
                            self.gauge)
        return new, float(inf["error_after"]), planes.deviation(self.rel, new) if self.rel is not None else None


def _probe_options(opts: ReconOptions, scale: float) -> tuple[BAOptions, BAOptions]:
    """(final BA, probe BA) options of the focal search."""
    bo = replace(opts.ba(motion_sigma=opts.motion_sigma_rel * scale), max_iterations=opts.final_max_iterations,
                 rel_tol=1e-4, max_work=opts.plane_prior_work)
    # probes: fewer trajectory observations per knot span (the search needs the valley, not every frame)
    probe_obs = opts.plane_prior_probe_obs_per_span
    bo_probe = replace(bo, max_obs_per_span=probe_obs) if probe_obs and (not bo.max_obs_per_span or
                                                                         probe_obs < bo.max_obs_per_span) else bo
    return bo, bo_probe


def _relation(state: State, scale: float, opts: ReconOptions, use_s: bool,
              use_d: bool) -> tuple[planes.PlaneRelation | None, str]:
    """The plane relation of a static + dynamic BA (planes.find_relation), else (None, why)."""
    if use_s and use_d and state.splines:
        return planes.find_relation(state, scale, opts.plane_prior_thr_rel, max_dev_deg=opts.plane_prior_max_dev_deg,
                                    seed=opts.seed, min_aspect=opts.plane_prior_min_aspect)
    if use_d:
        return None, "no static points in the BA (dynamic only)"
    return None, "no trajectories in the BA (static only)"


def _elapsed(t0: float, c0: float) -> dict:
    return {"seconds": time.perf_counter() - t0, "cpu_seconds": time.process_time() - c0}


def _flat_curvature(opts: ReconOptions, e: float) -> float:
    """The curvature at which moving the focal by 10 % raises the cost e by
    plane_prior_min_cost_rise of itself."""
    return 2 * opts.plane_prior_min_cost_rise * e / 0.1**2


def _observability(probes: _Probes, state: State, f0: float, sigma: float, why: str, use_d: bool,
                   opts: ReconOptions) -> dict:
    """Without a relation: the cost at +-2 plane_prior_step focal, and whether it rises enough
    for the focal to be observable (probe_cost_rise)."""
    step = 2 * opts.plane_prior_step
    fs = [f0 * (1 - step), f0, f0 * (1 + step)]
    for f in fs:
        probes.samples[f] = probes.at(f, state)
    E = np.array([probes.samples[g][1] for g in fs])
    rise, n_diverged = probe_cost_rise(np.log(np.array(fs) / f0), E, sigma, centre_is_minimum=not use_d)
    return {"applied": False, "reason": why, "cost_rise_rel": rise, "probe_step_rel": step,
            "probe_costs": E.tolist(), "probes_diverged": n_diverged,
            "focal_observable": bool(rise >= opts.plane_prior_min_cost_rise) if np.isfinite(rise) else None}


@dataclass
class _Search:
    centre: float  # the focal the search ended at
    start: State  # the probe state nearest to it
    x: float  # the last log-focal step (nan: no minimum)
    sig: float  # the combined relative 1-sigma of the focal
    fit: dict  # planes.combine's record
    rounds: int
    early: bool  # stopped because the predicted minimiser lies beyond plane_prior_stop_change


def _search(probes: _Probes, state: State, f0: float, sigma: float, opts: ReconOptions) -> _Search:
    """Minimise E + 0.5 |d|^2 / sigma^2 over the focal: planes.combine on the three probes
    nearest the centre, re-centred until it moves < 0.5 % (steps at most 30 %), at most
    plane_prior_max_iter rounds and plane_prior_max_change from f0."""
    samples = probes.samples
    centre, start, step = f0, state, opts.plane_prior_step
    x, sig, fit, rounds, early = 0.0, float("inf"), {}, 0, False
    for rounds in range(1, opts.plane_prior_max_iter + 1):
        for f in (centre * (1 - step), centre, centre * (1 + step)):
            if not any(abs(np.log(f / g)) < 1e-6 for g in samples):
                samples[f] = probes.at(f, start)
        fs = sorted(samples, key=lambda g: abs(np.log(g / centre)))[:3]
        d = np.log(np.array(fs) / centre)
        E = [samples[g][1] for g in fs]
        x, sig, fit = planes.combine(d, E, np.array([samples[g][2] for g in fs]), sigma, _flat_curvature(opts, min(E)))
        if not np.isfinite(x):
            break
        if abs(np.log(centre / f0) + x) > opts.plane_prior_stop_change:
            # the minimiser predicted from these probes lies far beyond the search range: no further
            # probes (they only walk there 30 % at a time to the same verdict)
            centre, early = centre * np.exp(x), True
            break
        x = float(np.clip(x, -0.3, 0.3))
        if abs(np.log(centre / f0) + x) > opts.plane_prior_max_change:
            centre = centre * np.exp(x)
            break
        nearest = min(samples, key=lambda g: abs(np.log(g / (centre * np.exp(x)))))
        centre, start = centre * np.exp(x), samples[nearest][0]
        if abs(x) < 0.005:
            break
        step = float(np.clip(abs(x) / 2, 0.02, 0.1))
    return _Search(centre, start, x, sig, fit, rounds, early)


def _probes_record(samples: dict, fit: dict, rel: planes.PlaneRelation) -> dict:
    """The search's probes, the cost's rise over 10 % focal and the relation."""
    fs = sorted(samples)
    E = np.array([samples[g][1] for g in fs])
    return {"cost_rise_rel": 0.5 * fit.get("cost_curvature", np.nan) * 0.1**2 / max(E.min(), 1e-12),
            "probes": [{"focal": g, "cost": samples[g][1], "deviation_deg": np.degrees(samples[g][2]).tolist()} for g in fs],
            **rel.summary()}


def _search_failure(s: _Search, f0: float, dev0: Array, opts: ReconOptions) -> dict:
    """Why the search's focal is not used ({} when it is)."""
    if not np.isfinite(s.x):
        return {"applied": False, "reason": "the focal search found no minimum"}
    if s.early or abs(np.log(s.centre / f0)) > opts.plane_prior_max_change:
        return {"applied": False, "met": False, "focal_searched": s.centre,
                "stopped_early": s.early,
                "reason": (f"the relation has no root within {opts.plane_prior_max_change:.0%} of the focal "
                           f"(search {'predicted' if s.early else 'reached'} {s.centre / f0 - 1:+.0%}; deviation "
                           f"{np.degrees(np.abs(dev0).max()):.1f} deg at the start)")}
    return {}


def _residual_failure(s: _Search, f0: float, dev0: Array, dev: Array, opts: ReconOptions) -> dict:
    """Why the final BA at the search's focal is not used ({} when it is)."""
    if np.degrees(np.abs(dev).max()) > opts.plane_prior_max_residual_deg:
        return {"applied": False, "met": False, "focal_searched": s.centre,
                "reason": (f"the relation cannot be met along the focal family: {np.degrees(np.abs(dev).max()):.1f} "
                           f"deg left at focal {s.centre / f0 - 1:+.1%} (> {opts.plane_prior_max_residual_deg:g}; "
                           f"{np.degrees(np.abs(dev0).max()):.1f} deg at the start)")}
    return {}


def plane_prior(problem: Problem, state: State, opts: ReconOptions, gauge) -> tuple[State, dict]:
    """Resolve the focal/structure family of a near-degenerate reconstruction with the
    ground-plane prior (webcam3d.recon.planes): the trajectory plane is parallel or
    perpendicular to the dominant static planes, within plane_prior_sigma_deg.

    The focal of the gauge's anchor camera parametrises the family. Each probe moves the
    reconstruction to a member with that focal (webcam3d.recon.family.transfer) and polishes
    it by a BA with that focal held (everything else free, outlier flags kept); it gives the
    BA cost E and the deviation d from the relation. The minimiser of E + 0.5 |d|^2 / sigma^2
    (planes.combine on the three probes nearest the centre, re-centred until it moves < 0.5 %)
    is kept, with a final BA whose anchor focal prior has the combined 1-sigma. Where E is well
    curved (a well-posed pair) it dominates and the focal hardly moves; on a flat valley the
    relation alone decides.

    "Flat" is measured by the cost's curvature: moving the focal by 10 % raises the cost by
    less than plane_prior_min_cost_rise of itself (`cost_rise_rel`). Without a relation, E is
    still probed at +-plane_prior_step * 2: the record then says whether the focal is
    observable at all (`focal_observable`).
    Returns (state, record); record["applied"] says whether the state changed."""
    t0, c0 = time.perf_counter(), time.process_time()
    use_s, use_d, _ = opts.flags
    if len(state.poses) < 2 or not (state.points or state.splines):
        return state, {"applied": False, "reason": "fewer than 2 cameras or no structure"}
    if all(problem.cams[c].prior == "fixed" for c in state.poses):  # probe BAs would only hold what is held
        return state, {"applied": False, "reason": "intrinsics held fixed: no focal to resolve or probe"}
    scale = scene_scale(state)
    rel, why = _relation(state, scale, opts, use_s, use_d)
    cam = gauge[0]
    sigma = np.radians(opts.plane_prior_sigma_deg)
    probes = _Probes(problem, gauge, *_probe_options(opts, scale), rel)
    f0 = float(state.intr[cam][0])
    rec: dict = {"camera": problem.names[cam], "focal_before": f0}
    if rel is None:
        return state, rec | _observability(probes, state, f0, sigma, why, use_d, opts) | _elapsed(t0, c0)
    dev0 = planes.deviation(rel, state)
    s = _search(probes, state, f0, sigma, opts)
    rec |= _probes_record(probes.samples, s.fit, rel)
    failed = _search_failure(s, f0, dev0, opts)
    if failed:
        return state, rec | failed | _elapsed(t0, c0)
    new, _, dev = probes.at(s.centre, s.start, float(np.clip(s.sig, 0.005, opts.f_prior_rel)), final=True)
    failed = _residual_failure(s, f0, dev0, dev, opts)
    if failed:
        return state, rec | failed | _elapsed(t0, c0)
    rec |= {"applied": True, "met": True, "focal_after": float(new.intr[cam][0]), "change_rel": float(new.intr[cam][0] / f0 - 1),
            "sigma_rel": s.sig, "rounds": s.rounds, "deviation_before_deg": float(np.degrees(np.abs(dev0).max())),
            "deviation_after_deg": float(np.degrees(np.abs(dev).max())), **s.fit, **_elapsed(t0, c0)}
    log.info("plane prior: %s focal %.1f -> %.1f (%.1f %%, sigma %.1f %%, %s), deviation %.2f -> %.2f deg, %d probes, "
             "%.1f s", rec["camera"], f0, rec["focal_after"], 100 * rec["change_rel"], 100 * s.sig, s.fit.get("cost_role"),
             rec["deviation_before_deg"], rec["deviation_after_deg"], len(probes.samples), rec["seconds"])
    return new, rec
