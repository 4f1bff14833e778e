"""Solve and verify the ``separation`` LMI (:mod:`observer.lmi.separation`,
docs/method.md section 12).

A first semidefinite program (the dilated blocks of every channel and of the decay with
one common slack ``G``) minimises ``sum_c w_c g_c^2`` (``g_c^2 = trace(B_c' P_c B_c)``,
``trace Z`` for noise); then up to ``refine`` solves with each slack fixed at the last
point's matrix and the gains free, each kept only when it is verified and lowers the
objective (docs/method.md section 12.3).  Every point is verified by assembling blocks
and taking eigenvalues:

1. the decay certificate of ``decay`` (and of ``meanvalue`` on the stated vertices) at
   ``P / lambda_min(P) >= I`` and ``L = P W``, against ``-margin / 2``, as every family;
2. each channel's dissipation inequality ``r^2 P_c - psi' P_c psi - C'C >= margin / 2``,
   the noise bound and ``P_c > 0`` (:data:`~observer.lmi.separation.FAMILY`), which is
   what the bounds ``g_c`` rest on.

The blocks the solver saw are assembled too (``checks["dilated"]``), for information: they
imply 1 and 2, which are what is certified.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from observer.certificate import PointCheck, check_point
from observer.decomposition import AugmentedModel
from observer.exceptions import ParameterError
from observer.lmi import decay, meanvalue
from observer.lmi.core import assemble, index_grid, outputs_common
from observer.lmi.sdp import SdpOutcome, solve_lmi
from observer.lmi.separation import (
    FAMILY,
    REFINE_FAMILY,
    SYNTHESIS_FAMILY,
    Channel,
    SeparationWeights,
    channels,
)

__all__ = ["DECAY_FLOOR", "OBJECTIVE_SLACK", "REFINE_TOL", "RELATIVE_MARGINS", "SeparationDesign",
           "design_separation"]

#: The decay matrix is asked ``P >= DECAY_FLOOR I`` (its scale is tied to the channels'
#: through the common slack ``G``; the verification normalises it to ``>= I``).
DECAY_FLOOR = 1e-3
#: Where the minimum misses the margin, a central point with the objective below
#: ``OBJECTIVE_SLACK`` times the minimum (plus the margin) is returned instead.
OBJECTIVE_SLACK = 1.02
#: A refinement solve is kept only when it lowers the objective by more than this fraction.
REFINE_TOL = 1e-2
#: A refinement solve asks each scaled part for at least the first of these margins (100
#: times Clarabel's tolerance; the absolute margin divided by a part's scale of up to 1e6
#: would be below the solver's precision); where its point fails a check, the step is
#: solved again with the next, and the loop stops when every one fails.
RELATIVE_MARGINS = (1e-6, 1e-5, 1e-4)
#: The Clarabel settings (:data:`observer.lmi.sdp.CLARABEL_RETRIES`) a refinement's minimum
#: is solved with first: with equilibration (the default) Clarabel stopped with a
#: numerical error on every refinement minimum of the robot's design measured
#: (benchmarks/bench_separation.py), so that try is made last, not first.
REFINE_MIN_RETRY = 1


@dataclass
class SeparationDesign:
    """A verified (or refuted) ``separation`` point.

    Attributes
    ----------
    feasible : bool
        Every check of the module docstring holds.
    gains : ndarray (q, n1, p) or None
        ``W_j = G^-1 F_j``.
    lyapunov : dict of ndarray
        ``P`` (decay, normalised ``>= I``) and ``P_<channel>``.
    bounds : dict of float
        Certified ``g_c`` per channel, in the units of ``fault_scale``: ``cross_i`` bounds
        ``sqrt(sum_k |other fault errors_k|^2)`` after a change ``d_i`` of fault ``i`` by
        ``g |d_i|`` (so also their peak), ``own_i`` bounds ``|e_i,k| <= g r^k |d_i|``,
        ``noise`` bounds the sum of the fault errors' variances.
    physical : dict of float
        ``cross_i`` and ``own_i`` in SI: the gain from ``d_i`` (its unit) to the other
        faults' (own) error in SI, i.e. ``g * scale_out / scale_in`` (the largest output
        scale for several other faults); ``noise`` unchanged.
    checks : dict of PointCheck
        ``dilated``, ``decay``, ``channels``.
    point : dict of ndarray
        The certificate's values (``P``, ``L = P W``, ``P_<channel>``, ``Z``): what
        :func:`observer.lmi.lmi_blocks` ``("separation", ...)`` assembles.
    problems : list of str
        Why the point is no certificate.
    objective, objectives : float, list of float
        ``sum_c w_c g_c^2`` at the point, and at each accepted solve (first, refinements).
    """

    feasible: bool
    status: str
    solver: str
    weights: SeparationWeights
    channels: list[Channel]
    gains: np.ndarray | None = None
    lyapunov: dict[str, np.ndarray] = field(default_factory=dict)
    bounds: dict[str, float] = field(default_factory=dict)
    physical: dict[str, float] = field(default_factory=dict)
    checks: dict[str, PointCheck] = field(default_factory=dict)
    point: dict[str, np.ndarray] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    objective: float | None = None
    objectives: list[float] = field(default_factory=list)
    n_blocks: int = 0
    block_size: int = 0
    n_variables: int = 0
    build_time_s: float = 0.0
    solve_time_s: float = 0.0


def _objective(chans: list[Channel], unit: Mapping[str, float] | None = None,
               norm: float | None = None):
    """``sum_c w_c g_c^2`` as a function of the decision matrices (affine); with ``unit``,
    of scaled ones (each matrix divided by ``unit[name]``), divided by ``norm``."""
    unit = {} if unit is None else unit
    norm = 1.0 if not norm else float(norm)

    def objective(v: Mapping[str, np.ndarray]) -> float:
        total = 0.0
        for c in chans:
            if c.kind == "noise":
                g2 = unit.get("Z", 1.0) * np.trace(v["Z"])
            else:
                name = f"P_{c.name}"
                g2 = unit.get(name, 1.0) * np.trace(c.B.T @ v[name] @ c.B)
            total += c.weight * g2
        return total / norm
    return objective


def _minimise(fam, aug: AugmentedModel, beta: float, data: dict, relaxation: str,
              margin: float, solver: str, floor: float, objective=None,
              min_retry: int = 0) -> SdpOutcome:
    """Minimise the objective over ``fam``'s blocks on the exactly reduced index set (``h``
    collapsed when ``Tt``, ``U`` are common, as for the triple families).  Where the
    minimum's point misses the margin (it lies on the boundary), a central point with the
    objective within :data:`OBJECTIVE_SLACK` of it instead (as the kappa families of
    :mod:`observer.synthesis` do); ``min_retry``: the Clarabel settings the minimum is
    solved with first (:func:`observer.lmi.sdp.solve_lmi`)."""
    index = index_grid(aug.q, relaxation, fam.outer(aug, data), h_common=outputs_common(aug))
    objective = _objective(data["channels"]) if objective is None else objective

    def solve(bound: float | None) -> SdpOutcome:
        return solve_lmi(lambda v: assemble(fam, aug, beta, v, relaxation, data, index),
                         fam.variables(aug, data), objective=objective,
                         floors={"P": floor}, margin=margin, solver=solver, bound=bound,
                         first_retry=min_retry if bound is None else 0)

    outcome = solve(None)
    if outcome.values is None or check_point(fam, aug, beta, outcome.values, margin,
                                             relaxation=relaxation, data=data).blocks_hold:
        return outcome
    second = solve(OBJECTIVE_SLACK * float(objective(outcome.values)) + margin)
    second.build_time_s += outcome.build_time_s
    second.solve_time_s += outcome.solve_time_s
    return second if second.values is not None else outcome


def _decay_check(aug: AugmentedModel, beta: float, P: np.ndarray, W: np.ndarray,
                 margin: float, relaxation: str, vertices) -> PointCheck:
    """``decay`` (and ``meanvalue`` on ``vertices``) at ``P`` normalised to ``>= I``."""
    Pn = P / np.linalg.eigvalsh(P)[0]
    values = {"P": Pn, "L": Pn @ W}
    check = check_point(decay.FAMILY, aug, beta, values, margin, relaxation=relaxation)
    if vertices is None:
        return check
    mv = check_point(meanvalue.FAMILY, aug, beta, values, margin, relaxation=relaxation,
                     data={"vertices": vertices})
    return mv if mv.max_block_eigenvalue > check.max_block_eigenvalue else check


def _channel_check(aug: AugmentedModel, beta: float, values: dict, data: dict,
                   relaxation: str, margin: float) -> PointCheck:
    """The dissipation inequalities (``FAMILY``) at the point, full index set; the
    Lyapunov floor is replaced by ``P_c > 0`` (their scale is the channel's own)."""
    check = check_point(FAMILY, aug, beta, values, margin, relaxation=relaxation, data=data)
    lam = min(np.linalg.eigvalsh(values[f"P_{c.name}"])[0] for c in data["channels"]) \
        if data["channels"] else 1.0
    return PointCheck(check.max_block_eigenvalue, check.worst_block,
                      1.0 if lam > 0 else float(lam), margin)


def _bounds(chans: list[Channel], values: dict, scale: tuple[float, ...]
            ) -> tuple[dict[str, float], dict[str, float]]:
    """``g_c`` (units of ``fault_scale``) and the same in SI for the fault channels."""
    bounds, physical = {}, {}
    for c in chans:
        P = values["Z"] if c.kind == "noise" else c.B.T @ values[f"P_{c.name}"] @ c.B
        bounds[c.name] = float(np.sqrt(max(np.trace(P), 0.0)))
        if c.kind == "noise":
            physical[c.name] = bounds[c.name]
            continue
        outs = [c.fault] if c.kind == "own" else [k for k in range(len(scale)) if k != c.fault]
        physical[c.name] = bounds[c.name] * max(scale[k] for k in outs) / scale[c.fault]
    return bounds, physical


def design_separation(aug: AugmentedModel, beta: float, weights=None, *,
                      margin: float = 1e-4, relaxation: str = "none",
                      solver: str = "CLARABEL", vertices: np.ndarray | None = None
                      ) -> SeparationDesign:
    """Solve the ``separation`` LMI, refine it, and verify every point (module docstring).

    Parameters
    ----------
    aug : AugmentedModel
        Eq. (16); its faults ``f = X1[r:]`` are the channels' faults.
    beta : float
        Decay rate ``0 < b < 1`` certified for the error (eq. 36, section 7).
    weights : SeparationWeights or mapping, optional
        The objective's weights (:class:`~observer.lmi.separation.SeparationWeights`).
    margin, relaxation, solver
        As for :func:`observer.synthesize`.
    vertices : ndarray (nv, n1, n1), optional
        ``Qt(s_v)`` of the mean-value region (docs/method.md section 9): every block then
        also holds there, so decay and bounds hold with the premise from the estimate.

    Returns
    -------
    SeparationDesign
        The last verified point whose objective was lower than the one before.
    """
    w = SeparationWeights.from_mapping(weights).checked(aug, beta)
    data = {"channels": channels(aug, w), "vertices": _checked_vertices(aug, vertices)}
    outcome = _minimise(SYNTHESIS_FAMILY, aug, beta, data, relaxation, margin, solver,
                        DECAY_FLOOR)
    design = _design_of(outcome, w, data)
    if outcome.values is None:
        design.problems.append(f"the solver found no point (status {outcome.status!r})")
        return design
    v = outcome.values
    _verify(design, aug, beta, np.linalg.solve(v["G"], v["F"]), v, data, relaxation,
            margin, (SYNTHESIS_FAMILY, v, data))
    design.objectives.append(design.objective)
    if design.feasible:
        design = _refined(design, aug, beta, data, relaxation, margin, solver)
    return design


def _checked_vertices(aug: AugmentedModel, vertices) -> np.ndarray | None:
    """``vertices`` as a finite (nv, n1, n1) stack, or None; ``ParameterError``."""
    if vertices is None:
        return None
    V = np.asarray(vertices, dtype=float)
    if V.ndim != 3 or V.shape[0] < 1 or V.shape[1:] != (aug.n1, aug.n1) or \
            not np.all(np.isfinite(V)):
        raise ParameterError(f"vertices: method 'separation' takes finite matrices Qt(s_v) "
                             f"of shape (nv, {aug.n1}, {aug.n1}), got shape {V.shape}")
    return V


def _design_of(outcome: SdpOutcome, w: SeparationWeights, data: dict) -> SeparationDesign:
    K, s, _ = outcome.shape
    return SeparationDesign(False, outcome.status, outcome.solver, w, data["channels"],
                            n_blocks=int(K), block_size=int(s),
                            n_variables=outcome.n_variables,
                            build_time_s=outcome.build_time_s,
                            solve_time_s=outcome.solve_time_s)


def _refined(design: SeparationDesign, aug: AugmentedModel, beta: float, data: dict,
             relaxation: str, margin: float, solver: str) -> SeparationDesign:
    """Refinement solves (:data:`~observer.lmi.separation.REFINE_FAMILY`): the slacks are
    the last point's Lyapunov matrices, so that point is (up to the margin) feasible and the
    objective cannot increase; stop when a solve fails a check or gains less than
    :data:`REFINE_TOL`."""
    for _ in range(design.weights.refine):
        nxt = None
        for relative in RELATIVE_MARGINS:
            nxt = _refined_once(design, aug, beta, data, relaxation, margin, solver, relative)
            if nxt is not None and nxt.feasible:
                break
        if nxt is None or not nxt.feasible or \
                nxt.objective > (1.0 - REFINE_TOL) * design.objective:
            break
        design = nxt
    return design


def _refined_once(design: SeparationDesign, aug: AugmentedModel, beta: float, data: dict,
                  relaxation: str, margin: float, solver: str, relative: float
                  ) -> SeparationDesign | None:
    """One refinement solve verified (None: no point); its times are added to ``design``'s
    and the new design carries the totals and the objectives so far."""
    out, step, solved = _refine_step(design, aug, beta, data, relaxation, margin, solver,
                                     relative)
    design.build_time_s += out.build_time_s
    design.solve_time_s += out.solve_time_s
    if out.values is None:
        return None
    nxt = _design_of(out, design.weights, data)
    _verify(nxt, aug, beta, out.values["W"], out.values, data, relaxation, margin,
            (REFINE_FAMILY, solved, step))
    nxt.objectives = [*design.objectives, nxt.objective]
    nxt.build_time_s, nxt.solve_time_s = design.build_time_s, design.solve_time_s
    nxt.n_blocks, nxt.n_variables = design.n_blocks, design.n_variables
    return nxt


def _refine_step(design: SeparationDesign, aug: AugmentedModel, beta: float, data: dict,
                 relaxation: str, margin: float, solver: str, relative: float
                 ) -> tuple[SdpOutcome, dict, dict | None]:
    """One refinement solve, each part scaled by its slack's largest eigenvalue ``s`` with
    the margin ``max(margin / s, relative)`` in the scaled units (the same problem up to
    that margin,
    :func:`~observer.lmi.separation.refine_blocks`): unscaled, its entries reach 1e6
    against a margin of 1e-4 and Clarabel fails or loses the smaller parts.  Returns the
    outcome with the point in the original scale, the data the solver saw and its point."""
    scale = {k: float(np.linalg.eigvalsh(P)[-1]) for k, P in design.lyapunov.items()}
    step = {**data, "slack": dict(design.lyapunov), "scale": scale,
            "shift": {k: max(margin / s, relative) for k, s in scale.items()}}
    noise = next((f"P_{c.name}" for c in data["channels"] if c.kind == "noise"), None)
    unit = {**scale, "Z": scale.get(noise, 1.0), "W": 1.0}
    out = _minimise(REFINE_FAMILY, aug, beta, step, relaxation, 0.0, solver,
                    1.0 / scale["P"], _objective(data["channels"], unit, design.objective),
                    min_retry=REFINE_MIN_RETRY)
    solved = None if out.values is None else dict(out.values)
    if out.values is not None:
        out.values = {k: x * unit[k] for k, x in out.values.items()}
    return out, step, solved


def _verify(design: SeparationDesign, aug: AugmentedModel, beta: float, W: np.ndarray,
            v: dict, data: dict, relaxation: str, margin: float, solved: tuple) -> None:
    """The three checks of the module docstring into ``design``; ``solved`` is the family,
    point and data the solver saw (its blocks are checked, its ``P`` floor is not)."""
    fam, point, fam_data = solved
    design.checks["dilated"] = check_point(fam, aug, beta, point, margin,
                                           relaxation=relaxation, data=fam_data)
    design.checks["decay"] = _decay_check(aug, beta, v["P"], W, margin, relaxation,
                                          data["vertices"])
    Pn = v["P"] / np.linalg.eigvalsh(v["P"])[0]
    values = {**{k: x for k, x in v.items() if k.startswith("P_") or k == "Z"},
              "P": Pn, "L": Pn @ W}
    design.checks["channels"] = _channel_check(aug, beta, values, data, relaxation, margin)
    design.point = values
    for name in ("decay", "channels"):  # the certificate; "dilated" is what the solver saw
        design.problems += [f"{name} check: {p}"
                            for p in design.checks[name].problems(design.status)]
    design.feasible = not design.problems
    design.objective = float(_objective(data["channels"])(v))
    design.gains = W
    design.lyapunov = {"P": Pn, **{k: x for k, x in v.items() if k.startswith("P_")}}
    design.bounds, design.physical = _bounds(data["channels"], v, design.weights.fault_scale)
