"""The estimators side by side (issue 8): the T-S observer against the EKF and the Kalman filter.

Pure functions from a typed :class:`~testbed.run.summary.RunSummary` (its ``estimators``
section) to table rows and to plain findings ("which estimator wins on what"); nothing
here reads a file or draws.

Definitions (as in ``testbed.run.metrics.estimator_metrics``):

* *own peak* of fault ``c``: the largest ``max |fh_c - f_c|`` over the transient windows
  after the changes of ``c`` itself. The estimate at the event is a prediction from
  earlier outputs, so it is at least the step: it says how far the estimate overshoots.
* *cross peak* of fault ``c``: the same after the changes of the *other* faults, i.e. the
  cross-coupling (an actuator-fault estimate disturbed by a sensor-fault step).
* *error after settling* and *bias*: ``max |error|`` and the signed mean error outside
  the transient windows.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from testbed.report.text import fmt, missing
from testbed.run.summary import EstimatorSummary, RunSummary

__all__ = [
    "ESTIMATOR_TITLES",
    "EstimatorRow",
    "best_of",
    "comparison_findings",
    "cross_peak",
    "estimator_rows",
    "event_settle_rows",
    "fault_names",
    "own_peak",
]

ESTIMATOR_TITLES = {
    "ts": "T-S observer",
    "ekf": "extended Kalman filter",
    "kalman": "steady-state Kalman filter",
}
"""How the report names the estimators of ``summary.estimators``."""

#: Two values closer than this (relative) are a tie: both estimators "win".
TIE_RTOL = 1e-9


def own_peak(estimator: EstimatorSummary, fault: str) -> float | None:
    """Largest error of ``fault``'s estimate in the transients after its own changes."""
    return _peak(estimator, fault, own=True)


def cross_peak(estimator: EstimatorSummary, fault: str) -> float | None:
    """Largest error of ``fault``'s estimate in the transients after another fault's change."""
    return _peak(estimator, fault, own=False)


def _peak(estimator: EstimatorSummary, fault: str, *, own: bool) -> float | None:
    peaks = [ev.peak_error.get(fault) for ev in estimator.events if (ev.name == fault) == own]
    peaks = [p for p in peaks if not missing(p)]
    return max(peaks) if peaks else None


@dataclass(frozen=True)
class EstimatorRow:
    """One estimator's numbers, per fault where they are per fault.

    Attributes
    ----------
    name : str
        The key in ``summary.estimators`` (``ts``, ``ekf``, ``kalman``).
    slowest_settle_s : float or None
        None when an event never settled (``unsettled`` > 0) or there are no events.
    unsettled : int
        Fault changes after which the estimate never entered its band.
    convergence_s : float or None
        Time to converge from the initial estimate (all faults); None: not before the
        first fault change.
    error_after_settling, bias, own_peak, cross_peak : dict
        Per fault name (see the module docstring).
    cost_per_sample_us : float or None
    """

    name: str
    slowest_settle_s: float | None
    unsettled: int
    convergence_s: float | None
    error_after_settling: dict[str, float | None]
    bias: dict[str, float | None]
    own_peak: dict[str, float | None]
    cross_peak: dict[str, float | None]
    cost_per_sample_us: float | None

    @property
    def title(self) -> str:
        """The estimator's name in words."""
        return ESTIMATOR_TITLES.get(self.name, self.name)


def _row(name: str, e: EstimatorSummary, faults: Sequence[str]) -> EstimatorRow:
    def signal(fault: str, key: str) -> float | None:
        value = e.signals.get(fault, {}).get(key)
        return None if missing(value) else value

    unsettled = sum(1 for ev in e.events if missing(ev.settle_time_s))
    return EstimatorRow(
        name=name, slowest_settle_s=e.slowest_settle_s, unsettled=unsettled,
        convergence_s=e.convergence.get("all") if isinstance(e.convergence, dict) else None,
        error_after_settling={f: signal(f, "max_abs_error_after_settling") for f in faults},
        bias={f: signal(f, "mean_error_after_settling") for f in faults},
        own_peak={f: own_peak(e, f) for f in faults},
        cross_peak={f: cross_peak(e, f) for f in faults},
        cost_per_sample_us=e.cost_per_sample_us,
    )


def fault_names(summary: RunSummary) -> list[str]:
    """The fault channels of the summary, in the order of its events, then its signals."""
    names = list(dict.fromkeys(f.name for f in summary.faults))
    for e in (summary.estimators or {}).values():
        for ev in e.events:
            names += [n for n in ev.peak_error if n not in names]
    return names


def estimator_rows(summary: RunSummary) -> list[EstimatorRow] | None:
    """One row per estimator of ``summary.estimators`` (None: the section is absent)."""
    if summary.estimators is None:
        return None
    faults = fault_names(summary)
    return [_row(name, e, faults) for name, e in summary.estimators.items()]


def event_settle_rows(summary: RunSummary) -> tuple[list[str], list[list[str]]]:
    """Settle time of every fault change for every estimator: header and rows.

    Events are matched between estimators by ``(name, event, onset_s)``; a cell is
    ``never`` when that estimator never settled, ``n/a`` when it has no such event.
    """
    estimators = summary.estimators or {}
    header = ["fault change", *estimators]
    keys: list[tuple[str, str, float]] = []
    for e in estimators.values():
        keys += [k for k in ((ev.name, ev.event, ev.onset_s) for ev in e.events)
                 if k not in keys]
    rows = []
    for name, event, onset in keys:
        cells = [f"{name} {event} at {fmt(onset, '.4g', unit='s')}"]
        for e in estimators.values():
            match = [ev for ev in e.events if (ev.name, ev.event, ev.onset_s) == (name, event,
                                                                                   onset)]
            if not match:
                cells.append("n/a")
            else:
                st = match[0].settle_time_s
                cells.append("never" if missing(st) else fmt(st, unit="s"))
        rows.append(cells)
    return header, rows


def best_of(values: dict[str, float | None], *, absolute: bool = False) -> list[str]:
    """The names with the smallest value (ties within :data:`TIE_RTOL`); [] if none known."""
    known = {k: abs(v) if absolute else v for k, v in values.items() if not missing(v)}
    if not known:
        return []
    low = min(known.values())
    return [k for k, v in known.items() if v <= low + TIE_RTOL * max(abs(low), 1e-300)]


def _finding(what: str, values: dict[str, float | None], unit: str = "", *,
             absolute: bool = False, spec: str = ".3g",
             shown: dict[str, str] | None = None) -> str | None:
    """``what: **winner** (value); other value, ...``; ``shown`` overrides a value's text."""
    winners = best_of(values, absolute=absolute)
    if not winners or len(values) < 2:
        return None
    shown = shown or {}
    others = ", ".join(f"{k} {shown.get(k, fmt(v, spec, unit))}" for k, v in values.items()
                       if k not in winners)
    best = fmt(values[winners[0]], spec, unit)
    if len(winners) == len(values):
        return f"{what}: all equal ({best})"
    won = " and ".join(winners)
    return f"{what}: **{won}** ({best})" + (f"; {others}" if others else "")


def comparison_findings(rows: Sequence[EstimatorRow], faults: Sequence[str],
                        units: dict[str, str] | None = None) -> list[str]:
    """Plain statements of which estimator is best on each metric (smaller is better).

    One line per metric: slowest settling, time to converge, and per fault the error
    after settling, the absolute bias, the cross-coupling peak, then the cost per sample.
    A metric is left out when fewer than two estimators have it; ties name every winner.
    """
    units = units or {}
    lines = [
        _finding("settle time (the slowest fault change)",
                 {r.name: r.slowest_settle_s for r in rows}, "s",
                 shown={r.name: "never settled" for r in rows if r.unsettled}),
        _finding("time to converge from the initial estimate",
                 {r.name: r.convergence_s for r in rows}, "s"),
    ]
    for f in faults:
        u = units.get(f, "")
        lines += [
            _finding(f"{f}: error after settling",
                     {r.name: r.error_after_settling.get(f) for r in rows}, u),
            _finding(f"{f}: bias after settling (|mean error|)",
                     {r.name: r.bias.get(f) for r in rows}, u, absolute=True),
            _finding(f"{f}: cross-coupling peak (after the other faults' changes)",
                     {r.name: r.cross_peak.get(f) for r in rows}, u),
        ]
    lines.append(_finding("cost per sample", {r.name: r.cost_per_sample_us for r in rows},
                          "µs", spec=".2g"))
    return [line for line in lines if line is not None]

