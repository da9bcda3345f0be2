"""Levenberg-Marquardt on a bundle-adjustment `Graph` (webcam3d.recon.graph) with the
batched linearisation of its `Batch`, solved by the numpy normal equations
(webcam3d.recon.solve) or by GTSAM's sparse elimination."""

from __future__ import annotations

import logging

import gtsam
import numpy as np

from webcam3d.recon.graph import Graph

log = logging.getLogger(__name__)
Array = np.ndarray

LINEAR_SOLVER = "sparse"  # levenberg_marquardt's default: "sparse" (webcam3d.recon.solve) or "gtsam"


def _damping(lin: gtsam.GaussianFactorGraph, dims: dict[int, list[int]], diag: dict[int, Array], lam: float,
             floor: float) -> gtsam.GaussianFactorGraph:
    """lin plus Marquardt damping lam * diag(J^T J) (floored) on every variable; dims maps a
    dimension to the keys of that dimension, damped three per factor (fewer Python-built
    factors)."""
    damped = gtsam.GaussianFactorGraph()
    damped.push_back(lin)  # shares lin's factors (they are not modified): no deep copy
    for dim, keys in dims.items():
        K = len(keys)
        D = np.array([diag[k] if k in diag else np.zeros(dim) for k in keys]).reshape(K, dim)
        D = np.sqrt(lam * np.maximum(D, floor))
        G = -(-K // 3)
        Z = np.zeros((3 * G, 3 * dim, dim))
        j = np.arange(K) % 3
        i = np.arange(dim)
        Z[np.arange(K)[:, None], j[:, None] * dim + i[None], i[None]] = D
        b3 = np.zeros(3 * dim)
        for g in range(K // 3):
            k = 3 * g
            damped.add(gtsam.JacobianFactor(keys[k], Z[k], keys[k + 1], Z[k + 1], keys[k + 2], Z[k + 2], b3, _UNIT[3 * dim]))
        for k in range(3 * (K // 3), K):
            damped.add(gtsam.JacobianFactor(keys[k], Z[k, (k % 3) * dim : (k % 3 + 1) * dim], np.zeros(dim), _UNIT[dim]))
    return damped


_UNIT = {d: gtsam.noiseModel.Unit.Create(d) for d in range(1, 19)}


def _value_vector(values: gtsam.Values, k: int) -> Array:
    c = chr(gtsam.Symbol(k).chr())
    return values.atPoint3(k) if c in "pc" else values.atVector(k)


def evaluate_at(G: "Graph", values: gtsam.Values, jac: bool) -> float:
    """Arm G's batch at `values` and return the graph error there (= G.graph.error(values))."""
    G.batch.evaluate(values, jac)
    return G.batch.error() + G.rest.error(values)


def levenberg_marquardt(G: "Graph", values: gtsam.Values, max_iterations: int, rel_tol: float = 1e-4,
                        lam0: float = 1e-4, max_work: float = 0.0, solver: str = "") -> tuple[gtsam.Values, int, bool]:
    """Levenberg-Marquardt (Marquardt scaling, Nielsen's damping update) with the batched
    linearisation of `G.batch`.

    solver "sparse" (the default, LINEAR_SOLVER) assembles the normal equations from the batch
    in numpy and solves them by a Schur complement on the cameras with a banded Cholesky of the
    points (webcam3d.recon.solve); "gtsam" linearises the
    graph with GTSAM and uses its sparse elimination, cameras eliminated last (a Schur
    complement on the cameras). Both solve the same damped system (to rounding); a graph the
    sparse path does not support takes GTSAM's.

    Stops when an accepted step lowers the error by less than rel_tol (relative), when no
    damping gives a lower error, after max_iterations linearisations, or (max_work > 0) once
    iterations x residual rows reach max_work million (a budget that, unlike CPU time, gives
    the same result on a loaded machine). Returns (values, iterations, converged).
    """
    from webcam3d.recon.solve import NormalEquations

    rows = G.rows
    err = evaluate_at(G, values, False)
    normal = None
    if (solver or LINEAR_SOLVER) == "sparse" and G.priors is not None:
        normal = NormalEquations(G, values)
        if not normal.supported:
            normal = None
    last = [k for k in values.keys() if chr(gtsam.Symbol(k).chr()) in "xks"]
    dims: dict[int, list[int]] = {}
    for k in values.keys() if normal is None else []:
        dims.setdefault(6 if chr(gtsam.Symbol(k).chr()) == "x" else len(np.atleast_1d(_value_vector(values, k))), []).append(k)
    ordering = None
    lam, nu = lam0, 2.0
    for it in range(1, max_iterations + 1):
        evaluate_at(G, values, True)
        if normal is not None:
            normal.assemble(values)
        else:
            lin = G.graph.linearize(values)
            if ordering is None:
                ordering = gtsam.Ordering.ColamdConstrainedLastGaussianFactorGraph(lin, last) if last \
                    else gtsam.Ordering.ColamdGaussianFactorGraph(lin)
        diag = G.batch.diag
        floor = 1e-9 * max(G.batch.diag_max, 1.0)
        accepted = False
        for _ in range(12):
            try:
                if normal is not None:
                    delta, pred = normal.solve(lam, diag, floor)
                else:
                    delta = _damping(lin, dims, diag, lam, floor).optimize(ordering)
                    pred = err - lin.error(delta)
            except RuntimeError as exc:  # indeterminant linear system: more damping
                log.debug("LM %d: %s", it, exc)
                lam, nu = lam * nu, nu * 2
                continue
            cand = values.retract(delta)
            e = evaluate_at(G, cand, False)
            rho = (err - e) / pred if pred > 0 else -1.0
            if np.isfinite(e) and e < err and rho > 0:
                lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                accepted = True
                break
            lam, nu = lam * nu, nu * 2
        if not accepted:
            evaluate_at(G, values, False)
            return values, it, True
        rel = (err - e) / max(err, 1e-300)
        log.debug("LM %d: error %.6g -> %.6g (lambda %.3g)", it, err, e, lam)
        values, err = cand, e
        if rel < rel_tol:
            return values, it, True
        if max_work > 0 and it * rows >= max_work * 1e6:
            return values, it, False
    return values, max_iterations, False

