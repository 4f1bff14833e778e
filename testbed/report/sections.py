"""The report's sections on estimators, certificates and plant-vs-model, as markdown lines.

Pure: each function formats what :mod:`~testbed.report.estimators`,
:mod:`~testbed.report.certificate` and :mod:`~testbed.report.mismatch` found in one
typed summary.  A summary without the section (an older run) gives one sentence saying
so instead of a table.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from testbed.report.certificate import SCOPE, certificate_finding
from testbed.report.control import control_lines
from testbed.report.detection import detection_lines
from testbed.report.estimators import (
    EstimatorRow,
    best_of,
    comparison_findings,
    estimator_rows,
    event_settle_rows,
    fault_names,
)
from testbed.report.mismatch import plant_model_finding
from testbed.report.text import fmt, table, unit_text
from testbed.run.record import RunRecord
from testbed.run.summary import RunSummary

__all__ = ["certificate_lines", "estimator_lines", "fault_units", "plant_model_lines",
           "summary_lines"]

#: (label, value of a row, unit key or fixed unit, compare absolute values)
_Metric = tuple[str, Callable[[EstimatorRow], float | None], str, bool]


def _metrics(faults: Sequence[str], units: dict[str, str]) -> list[_Metric]:
    metrics: list[_Metric] = [
        ("settle time (the slowest fault change)", lambda r: r.slowest_settle_s, "s", False),
        ("time to converge from the initial estimate", lambda r: r.convergence_s, "s", False),
    ]
    for f in faults:
        u = units.get(f, "")
        metrics += [
            (f"{f}: max error after settling", lambda r, f=f: r.error_after_settling[f], u,
             False),
            (f"{f}: bias after settling (mean error)", lambda r, f=f: r.bias[f], u, True),
            (f"{f}: peak error after its own changes", lambda r, f=f: r.own_peak[f], u, False),
            (f"{f}: peak error after the other faults' changes (cross-coupling)",
             lambda r, f=f: r.cross_peak[f], u, False),
        ]
    return metrics + [("cost per sample", lambda r: r.cost_per_sample_us, "µs", False)]


def _cell(row: EstimatorRow, label: str, value: float | None, unit: str, best: bool) -> str:
    if value is None and label.startswith("settle time") and row.unsettled:
        return f"never ({row.unsettled} change(s))"
    text = fmt(value, ".0f" if unit == "µs" else ".3g", unit=unit)
    return f"**{text}**" if best else text


def comparison_table(rows: Sequence[EstimatorRow], faults: Sequence[str],
                     units: dict[str, str]) -> list[str]:
    """One row per metric, one column per estimator; the best of each row in bold."""
    body = []
    for label, get, unit, absolute in _metrics(faults, units):
        values = {r.name: get(r) for r in rows}
        best = best_of(values, absolute=absolute) if len(rows) > 1 else []
        body.append([label, *(_cell(r, label, values[r.name], unit, r.name in best)
                              for r in rows)])
    return table(["metric", *(f"{r.title} (`{r.name}`)" for r in rows)], body)


def estimator_lines(summary: RunSummary, units: dict[str, str]) -> list[str]:
    """``### Estimators compared``: the metrics table, settle per event, the findings."""
    lines = ["### Estimators compared", ""]
    rows = estimator_rows(summary)
    if rows is None:
        return lines + ["summary.json has no estimators section (a run written before the "
                        "baselines existed): no comparison.", ""]
    faults = fault_names(summary)
    peaks = ("Peaks are the largest error over the transient window after each fault "
             "change; on the changed fault they start near the step itself, since the "
             "estimate at the change is a prediction from earlier outputs.")
    if len(rows) < 2:
        lines += [f"Only the {rows[0].title if rows else 'T-S observer'} ran (the scenario "
                  f"lists no `baselines`): its metrics alone. {peaks}", ""]
    else:
        lines += ["All estimators see the same sampled `u` and `y`; the T-S estimate at "
                  "sample k has used the outputs up to k-1 and the baselines are scored on "
                  "their prediction of sample k from the same outputs. Smaller is better; "
                  f"the best of each row is in bold. {peaks}", ""]
    lines += comparison_table(rows, faults, units)
    header, settle_rows = event_settle_rows(summary)
    if settle_rows:
        lines += ["Settle time after each fault change (in the event's band):", ""]
        lines += table(header, settle_rows)
    findings = comparison_findings(rows, faults, units)
    if findings:
        lines += ["Where each one wins:", ""] + [f"- {f}" for f in findings] + [""]
    return lines


def certificate_lines(summary: RunSummary) -> list[str]:
    """``### Certificate``: region, certified decay, and whether the run stayed inside."""
    finding = certificate_finding(summary)
    lines = ["### Certificate (weights from the estimate)", "", f"{finding.text[0].upper()}"
             f"{finding.text[1:]}.", ""]
    if finding.rows:
        lines += table(["quantity", "value"], finding.rows) + [SCOPE, ""]
    return lines


def plant_model_lines(summary: RunSummary) -> list[str]:
    """``### Plant and model``: one line when they agree, the parameters side by side when not."""
    finding = plant_model_finding(summary)
    lines = ["### Plant and the observer's model", "", f"{finding.text}.", ""]
    if finding.status != "differ":
        return lines
    lines += table(["parameter", "plant (MuJoCo)", "model (observer)", "mismatch"],
                   finding.rows)
    if finding.effects:
        lines += table(["unmodelled effect in the plant", "value"],
                       [[k, fmt(v)] for k, v in finding.effects.items()])
    return lines


def fault_units(record: RunRecord) -> dict[str, str]:
    """Each fault's unit as the report writes it (``"V"``, ``"rad"``; ``""`` when none)."""
    return {name: unit_text(record.fault_units, j) for j, name in enumerate(record.fault_names)}


def summary_lines(summary: RunSummary, units: dict[str, str]) -> list[str]:
    """The estimators compared, the certificate, the plant against the observer's model
    and the closed loops of a ``[control]`` run.

    The report's sections of one run, written once: the report's run section and the
    metadata document of the run's Rerun recording (``testbed run``) both show them.
    """
    return estimator_lines(summary, units) + detection_lines(summary, units) + \
        certificate_lines(summary) + plant_model_lines(summary) + control_lines(summary)
