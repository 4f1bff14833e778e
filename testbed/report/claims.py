"""The paper's claims, each a small pure function from the typed summaries to a verdict.

Claims checked (numbers as in the report's table):

1. Theorem (31) is feasible with β = 0.5 (read from ``paper_theorem``).
2. The estimates catch up in about 0.3 s (the settle times of every fault event).
3. The observer is valid with unmeasured premise variables (the run's verdict, its
   sector flag, the largest rule-weight mismatch ``max |μ_true - μ_est|``, and whether
   the gains' mean-value certificate covers the run: :mod:`testbed.report.certificate`).

Nothing here reads a file or draws: a claim is a function of :class:`RunEvidence`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from testbed.report.certificate import certificate_finding
from testbed.report.text import fmt, missing, verdict
from testbed.run.summary import RunSummary, SynthesisSummary, sector_text

__all__ = [
    "ABOUT_FACTOR",
    "CLAIMED_SETTLE_S",
    "SETTLE_BAND",
    "ClaimRow",
    "RunEvidence",
    "claim_rows",
    "max_weight_mismatch",
    "premise_claim",
    "settling_claim",
    "theorem_claims",
]

CLAIMED_SETTLE_S = 0.3
"""The paper's "estimates catch up in about 0.3 s"."""

ABOUT_FACTOR = 1.5
"""A measured settle time within this factor of :data:`CLAIMED_SETTLE_S` counts as "about"."""

SETTLE_BAND = 0.05
"""The paper's settling band, as a fraction of the fault step magnitude (5 %); the runs
measure against their own band (``FaultEvent.band``, from the scenario's bounds)."""


@dataclass(frozen=True)
class RunEvidence:
    """What the claims read from one run.

    Attributes
    ----------
    label : str
        The run's name in the report.
    tag : str
        The label with the synthesis method, for the table's "run" column.
    summary : RunSummary
    weight_mismatch : float or None
        ``max |μ_true - μ_est|`` over the run (None without an observer estimate).
    """

    label: str
    tag: str
    summary: RunSummary
    weight_mismatch: float | None


@dataclass(frozen=True)
class ClaimRow:
    """One row of the claims table."""

    number: str
    claim: str
    run: str
    measured: str
    verdict: str

    def cells(self) -> list[str]:
        """The row as table cells."""
        return [self.number, self.claim, self.run, self.measured, self.verdict]


def max_weight_mismatch(mu_true: np.ndarray, mu_est: np.ndarray) -> float | None:
    """``max |μ_true - μ_est|`` over the finite entries; None when there are none."""
    diff = np.abs(np.asarray(mu_true, dtype=float) - np.asarray(mu_est, dtype=float))
    diff = diff[np.isfinite(diff)]
    return float(diff.max()) if diff.size else None


def theorem_claims(runs: Sequence[RunEvidence]) -> list[ClaimRow]:
    """Claim 1, one row per distinct outcome of Theorem (31) among the runs."""
    groups: dict[tuple[str, str, str], list[RunEvidence]] = {}
    for run in runs:
        th = run.summary.paper_theorem
        key = (fmt(None if th is None else th.feasible), fmt(None if th is None else th.status),
               fmt(None if th is None else th.reason))
        groups.setdefault(key, []).append(run)
    rows = []
    for (feasible, status, reason), members in groups.items():
        th = members[0].summary.paper_theorem
        beta = fmt(None if th is None else th.beta)
        eig = fmt(None if th is None else th.max_block_eigenvalue)
        measured = (f"feasible: {feasible} (β = {beta}, status {status}, "
                    f"max block eigenvalue {eig}); reason: {reason}")
        if feasible == "n/a":
            outcome = "n/a"
        elif feasible == "yes":
            outcome = "reproduced"
        else:
            outcome = "**not reproduced**: the LMI (31) is infeasible"
        who = "all runs" if len(members) == len(runs) else ", ".join(r.label for r in members)
        rows.append(ClaimRow("1", "Theorem (31) is feasible with β = 0.5", who, measured,
                             outcome))
    return rows


def _settle_times(summary: RunSummary) -> tuple[list[float], int, list[float]]:
    """Settle times of the events that settled, the number that did not, the bounds."""
    times = [f.settle_time_s for f in summary.faults if f.settled]
    bounds = [f.settle_bound_s for f in summary.faults if not missing(f.settle_bound_s)]
    return times, len(summary.faults) - len(times), bounds


def _settling_verdict(synthesis: SynthesisSummary, worst: float | None, unsettled: int,
                      bound: float | None) -> str:
    if not synthesis.feasible:
        return "n/a: no observer (its synthesis was infeasible)"
    if unsettled:
        return "**not reproduced**: an estimate never settled"
    if worst <= ABOUT_FACTOR * CLAIMED_SETTLE_S:
        return "consistent"
    if bound is not None and worst <= bound:
        return "slower than 0.3 s, within the testbed bound"
    return "**not reproduced**: slower than claimed"


def settling_claim(run: RunEvidence) -> ClaimRow:
    """Claim 2 for one run: the slowest settling against about 0.3 s."""
    times, unsettled, bounds = _settle_times(run.summary)
    n = len(times) + unsettled
    bound = max(bounds) if bounds else None
    if n == 0:
        measured, outcome = "no fault events measured", "n/a"
    else:
        worst = max(times) if times else None
        measured = (f"max settle time over {n} fault event(s): {fmt(worst, unit='s')}"
                    + (f", {unsettled} never settled" if unsettled else "")
                    + f" (testbed bound {fmt(bound, unit='s')})")
        outcome = _settling_verdict(run.summary.synthesis, worst, unsettled, bound)
    return ClaimRow("2", "Estimates catch up in about 0.3 s", run.tag, measured, outcome)


def premise_claim(run: RunEvidence) -> ClaimRow:
    """Claim 3 for one run: the observer with weights from its own estimate.

    When the summary has a certificate, the measured column says what it proves and the
    verdict of a passing run says whether a proof covers it (a pass outside the proven
    region is evidence from this run only).
    """
    s, mismatch = run.summary, run.weight_mismatch
    proof = certificate_finding(s)
    measured = (f"weights computed from the estimate; max |μ_true - μ_est| = {fmt(mismatch)}; "
                f"run {verdict(s.passed)}; sector |θ_l| ≤ {sector_text(s, 'π')} held: "
                f"{fmt(s.sector_ok)}")
    if proof.status != "absent":
        measured += f"; certificate: {proof.text}"
    if not s.synthesis.feasible or mismatch is None:
        outcome = "n/a: no observer estimate in this run"
    elif not s.sector_ok:
        outcome = "**not covered**: the run left the sector"
    elif not s.passed:
        outcome = "**not reproduced**: the run failed its checks"
    elif proof.covered:
        outcome = "holds in this run, and a proof covers the whole run"
    elif proof.status == "covered on the model":
        outcome = ("holds in this run; the proof covers the observer's model, not the "
                   "plant-model difference")
    elif proof.status == "absent":
        outcome = "holds in this run"
    else:
        outcome = "holds in this run, not covered by a proof"
    return ClaimRow("3", "Valid with unmeasured premise variables", run.tag, measured, outcome)


def claim_rows(runs: Sequence[RunEvidence]) -> list[ClaimRow]:
    """The whole claims table: claim 1 once per outcome, claims 2 and 3 once per run."""
    return [*theorem_claims(runs), *(settling_claim(r) for r in runs),
            *(premise_claim(r) for r in runs)]
