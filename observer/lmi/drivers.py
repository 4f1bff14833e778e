"""The methods that run their own sequence of solves, as :func:`observer.synthesize` answers.

``separation`` (:mod:`observer.lmi.separation_solve`) and ``kalman_gains``
(:mod:`observer.lmi.kalman_gains`) are not one LMI of the affine-map pipeline of
:mod:`observer.synthesis`, so :data:`DRIVERS` maps each to a function that returns the
keyword arguments of :class:`observer.SynthesisResult` (this module does not import
:mod:`observer.synthesis`, which imports it: no cycle).  Their certificates are verified
here as everywhere: blocks assembled at the returned point, eigenvalues against the margin.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from observer.certificate import PointCheck, check_point
from observer.decomposition import AugmentedModel
from observer.diagnosis import psi_spectral_radii
from observer.lmi import given_gains
from observer.lmi import kalman_gains as kalman
from observer.lmi.channel_bounds import cross_bounds
from observer.lmi.core import Var, index_grid
from observer.lmi.sdp import solve_lmi
from observer.lmi.separation_solve import SeparationDesign, design_separation

__all__ = ["DRIVERS", "kalman_fields", "separation_fields"]


def _base(method: str, beta: float, margin: float, relaxation: str) -> dict[str, Any]:
    return {"method": method, "beta": float(beta), "margin": float(margin),
            "relaxation": relaxation, "feasible": False}


def _gain_fields(aug: AugmentedModel, W: np.ndarray, P: np.ndarray, check: PointCheck
                 ) -> dict[str, Any]:
    radii = psi_spectral_radii(aug, W)
    ev = np.linalg.eigvalsh(P)
    return {"gains": W, "psi_radii": radii, "achieved_decay": float(radii.max()),
            "lyapunov": {"P": P}, "condition_number": float(ev[-1] / ev[0]),
            "max_block_eigenvalue": check.max_block_eigenvalue,
            "worst_block": [int(a) + 1 for a in check.worst_block]}


def _bound_findings(design: SeparationDesign) -> list[str]:
    out = []
    for c in design.channels:
        g, si = design.bounds[c.name], design.physical[c.name]
        what = {"cross": "to the other faults' errors (energy and peak, per unit step)",
                "own": f"to its own error, |e_k| <= g {c.rate:g}^k per unit step",
                "noise": "noise to the fault errors (sum of variances)"}[c.kind]
        src = "" if c.fault is None else f"fault {c.fault + 1}'s change "
        out.append(f"certified {c.name}: g = {g:.4g} (fault_scale units), {si:.4g} in SI: "
                   f"{src}{what}")
    return out


def separation_fields(aug: AugmentedModel, beta: float, margin: float, relaxation: str,
                      solver: str, vertices: np.ndarray | None, options) -> dict[str, Any]:
    """:func:`~observer.lmi.separation_solve.design_separation` as ``SynthesisResult``
    fields; ``options`` are its weights (``kappa`` reports the largest certified cross
    gain in SI)."""
    d = design_separation(aug, beta, options, margin=margin, relaxation=relaxation,
                          solver=solver, vertices=vertices)
    out = _base("separation", beta, margin, relaxation)
    out.update(status=d.status, solver=d.solver, n_blocks=d.n_blocks,
               block_size=d.block_size, n_variables=d.n_variables,
               build_time_s=d.build_time_s, solve_time_s=d.solve_time_s,
               findings=[f"objective after each accepted solve: "
                         f"{', '.join(f'{j:.4g}' for j in d.objectives)}"])
    if not d.feasible:
        out["reason"] = " ".join(p[0].upper() + p[1:] + "." for p in d.problems)
        return out
    out.update(_gain_fields(aug, d.gains, d.lyapunov["P"], d.checks["decay"]))
    out["feasible"] = True
    cross = [d.physical[c.name] for c in d.channels if c.kind == "cross"]
    out["kappa"] = max(cross) if cross else None
    out["findings"] += _bound_findings(d)
    return out


def _fixed_gain_blocks(aug: AugmentedModel, beta: float, W: np.ndarray,
                       vertices: np.ndarray | None) -> Callable[[dict], np.ndarray]:
    """The decay blocks of ``W`` over ``(j, h)`` and the ``meanvalue`` blocks on
    ``vertices``: affine in ``P`` alone."""
    pairs = index_grid(aug.q, "none", 1)
    triples = None if vertices is None else index_grid(aug.q, "none", len(vertices))

    def blocks(v: Mapping[str, np.ndarray]) -> np.ndarray:
        out = kalman.blocks(aug, beta, {"P": v["P"], "L": v["P"] @ W}, pairs, {})
        if triples is None:
            return out
        data = {"vertices": vertices, "gains": W}
        return np.concatenate([out, given_gains.blocks(aug, beta, v, triples, data)])
    return blocks


def kalman_fields(aug: AugmentedModel, beta: float, margin: float, relaxation: str,
                  solver: str, vertices: np.ndarray | None, options) -> dict[str, Any]:
    """:func:`~observer.lmi.kalman_gains.kalman_gains` certified afterwards: a ``P >= I``
    for the decay blocks at ``L = P W`` (and the ``meanvalue`` blocks on ``vertices``);
    with ``options["fault_scale"]`` (the fault units) also each cross channel's H2 bound
    for the fixed gains (:func:`observer.lmi.channel_bounds.cross_bounds`)."""
    t0 = time.perf_counter()
    scale = None
    if isinstance(options, Mapping) and "fault_scale" in options:
        options = dict(options)
        scale = options.pop("fault_scale")
    W = kalman.kalman_gains(aug, kalman.KalmanNoise.from_mapping(aug, options))
    out = _base("kalman_gains", beta, margin, "none")
    sdp = solve_lmi(_fixed_gain_blocks(aug, beta, W, vertices),
                    [Var("P", (aug.n1, aug.n1), True)], floors={"P": 1.0}, margin=margin,
                    solver=solver)
    out.update(status=sdp.status, solver=sdp.solver, n_blocks=int(sdp.shape[0]),
               block_size=int(sdp.shape[1]), n_variables=sdp.n_variables,
               build_time_s=time.perf_counter() - t0 - sdp.solve_time_s,
               solve_time_s=sdp.solve_time_s,
               findings=["gains from the DARE of each rule; the LMI only certifies them"])
    radii = psi_spectral_radii(aug, W)
    if sdp.values is None:
        out["reason"] = (f"No P certifies decay {beta:g} for the Kalman gains (status "
                         f"{sdp.status!r}); the largest spectral radius of Qt_j - W_j Tt_h "
                         f"is {radii.max():.4g}.")
        return out
    P = sdp.values["P"]
    check = check_point(kalman.FAMILY, aug, beta, {"P": P, "L": P @ W}, margin)
    if vertices is not None:
        mv = check_point(given_gains.FAMILY, aug, beta, {"P": P}, margin,
                         data={"vertices": vertices, "gains": W})
        check = mv if mv.max_block_eigenvalue > check.max_block_eigenvalue else check
    out.update(_gain_fields(aug, W, P, check))
    problems = check.problems(sdp.status)
    out["feasible"] = not problems
    if problems:
        out["reason"] = " ".join(p[0].upper() + p[1:] + "." for p in problems)
    elif scale is not None and aug.n_f > 1:
        _cross_findings(out, cross_bounds(aug, W, scale, vertices=vertices, margin=margin,
                                          solver=solver))
    return out


def _cross_findings(out: dict[str, Any], bounds) -> None:
    """The certified cross-coupling bounds of given gains as findings; ``kappa`` the
    largest in SI (None when one channel has no verified bound)."""
    for b in bounds:
        if b.bound is None:
            out["findings"].append(f"no certified bound for {b.name} (the largest "
                                   f"eigenvalue of its inequality: {b.max_eigenvalue:.3g})")
            continue
        out["findings"].append(
            f"certified {b.name}: g = {b.bound:.4g} (fault_scale units), {b.physical:.4g} "
            f"in SI: fault {int(b.name.split('_')[1]) + 1}'s change to the other faults' "
            "errors (energy and peak, per unit step), for the fixed gains")
    known = [b.physical for b in bounds]
    out["kappa"] = None if None in known or not known else max(known)


#: Method -> function returning the ``SynthesisResult`` fields (see the module docstring).
DRIVERS: dict[str, Callable[..., dict[str, Any]]] = {
    "separation": separation_fields, "kalman_gains": kalman_fields}
