"""Verify and explain: the last stages of :func:`observer.synthesize`.

The returned point is checked on every block (:meth:`LmiProblem.check
<observer.synthesis_build.LmiProblem.check>`: a point that violates the margin is
infeasible whatever the solver's status said); only a verified point gives gains (eq. 33),
their decay (eq. 28) and an attenuation.  The findings and the reason of an infeasible
answer are computed from the matrices (:mod:`observer.diagnosis`).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from observer.decomposition import AugmentedModel
from observer.diagnosis import (
    common_lyapunov_sentence,
    detectability_findings,
    psi_spectral_radii,
)
from observer.lmi.core import LmiFamily, assemble
from observer.synthesis_result import SynthesisResult

if TYPE_CHECKING:
    from observer.synthesis_build import LmiProblem
    from observer.synthesis_solve import SolveOutcome

__all__ = ["diagnosed_infeasible", "explain", "reason", "verify"]


def _certified_quantities(result: SynthesisResult, lp: LmiProblem,
                          values: dict[str, np.ndarray]) -> None:
    """Gains (eq. 33), their decay (eq. 28) and the attenuation of a verified point."""
    main = values[lp.family.lyapunov[0]]
    result.feasible = True
    W = np.linalg.solve(main, values["L"])
    result.gains = W
    result.psi_radii = psi_spectral_radii(lp.aug, W)
    result.achieved_decay = float(result.psi_radii.max())
    if lp.family.attenuation:
        result.kappa = float(np.sqrt(max(float(values[lp.family.attenuation][0, 0]), 0.0)))
    if lp.family.name == "l2":
        # V+ <= b^2 V + kappa^2 |w|^2 gives limsup V <= kappa^2 w^2 / (1 - b^2),
        # and |gamma1|^2 <= V / lambda_min(P) (P >= I is asked, >= 0.5 checked).
        result.ultimate_bound_gain = result.kappa / float(
            np.sqrt((1.0 - lp.beta**2) * np.linalg.eigvalsh(main)[0]))


def verify(lp: LmiProblem, outcome: SolveOutcome, result: SynthesisResult
           ) -> tuple[dict[str, np.ndarray] | None, list[str]]:
    """Check the returned point (:func:`observer.certificate.check_point`) into ``result``.

    Returns the decision matrices at the point (None: no point) and the sentences that
    say why it is no certificate (empty when it is one).
    """
    if outcome.x is None:
        return None, [f"the solver found no point (status {outcome.status!r})"]
    values = lp.values(outcome.x)
    check = lp.check(outcome.x)
    result.max_block_eigenvalue = check.max_block_eigenvalue
    result.worst_block = [int(a) + 1 for a in check.worst_block]
    result.lyapunov = {name: values[name] for name in lp.family.lyapunov}
    ev = np.linalg.eigvalsh(values[lp.family.lyapunov[0]])
    result.condition_number = float(ev[-1] / ev[0]) if ev[0] > 0 else float("inf")
    problems = check.problems(outcome.status)
    if not problems:
        _certified_quantities(result, lp, values)
    return values, problems


def explain(result: SynthesisResult, lp: LmiProblem, values: dict[str, np.ndarray] | None,
            problems: list[str]) -> None:
    """Findings from the matrices, and the reason of an infeasible answer."""
    # "paper" reaches a solve only when none of its obstructions holds (synthesize
    # answers from them otherwise); detectability is not its question.
    if lp.family.name != "paper":
        det = detectability_findings(lp.aug, lp.beta, lp.data.get("vertices"))
        result.findings.extend(det)
        if not result.feasible:
            if det:
                problems = det + problems
            elif values is None:  # no point at all: say where the obstruction lies
                problems.append(common_lyapunov_sentence(lp.beta))
    if not result.feasible:
        result.reason = reason(problems)


def reason(problems: list[str]) -> str:
    """The sentences ``problems`` as one reason: each capitalised, each ending in a stop."""
    return " ".join(p[0].upper() + p[1:] + ("" if p.endswith(".") else ".") for p in problems)


def diagnosed_infeasible(fam: LmiFamily, aug: AugmentedModel, beta: float, margin: float,
                          relaxation: str, obstructions: list[str]) -> SynthesisResult:
    """The answer of a problem that a necessary condition already refutes: no solve."""
    t0 = time.perf_counter()
    zero = {v.name: np.zeros(v.shape) for v in fam.variables(aug, {})}
    K, s, _ = assemble(fam, aug, beta, zero, relaxation, {}).shape
    result = SynthesisResult(
        method=fam.name, beta=float(beta), margin=float(margin), relaxation=relaxation,
        feasible=False, status="infeasible", solver="none", n_blocks=int(K),
        block_size=int(s), n_variables=int(sum(v.size for v in fam.variables(aug, {}))),
        findings=[*obstructions, "answered from these necessary conditions, without a solve"],
    )
    result.reason = reason(obstructions)
    result.build_time_s = time.perf_counter() - t0  # the diagnosis (of the matrices)
    return result

