"""The report's detection section: every estimator's alarms scored, as markdown lines (pure).

From a typed summary's ``estimators.<name>.detection`` and ``detection`` sections
(``docs/diagnosis.md``): per estimator its thresholds, detections, isolations and false
alarms; per fault episode each estimator's delay, first alarmed channel and time to
clear. A summary without ``[detection]`` gives no lines.
"""

from __future__ import annotations

from testbed.report.text import fmt, table
from testbed.run.summary import RunSummary

__all__ = ["detection_lines"]


def _ms(value: float | None) -> str:
    return "missed" if value is None else f"{1e3 * value:.0f} ms"


def _overview(summary: RunSummary, units: dict[str, str]) -> list[str]:
    rows = []
    for name, e in (summary.estimators or {}).items():
        d = e.detection
        if d is None:
            continue
        taus = ", ".join(f"{f} {fmt(v, '.3g', unit=units.get(f, ''))}"
                         for f, v in d.thresholds.items())
        n = len(d.events)
        rows.append([f"`{name}`", taus, f"{d.detected} / {n}", f"{d.isolated} / {d.detected}",
                     str(d.false_alarms), fmt(d.fault_free_s, ".1f", unit="s"),
                     fmt(d.false_alarms_per_hour, ".3g")])
    return table(["estimator", "thresholds", "detected", "isolated", "false alarms",
                  "fault-free time", "false alarms / h"], rows)


def _events(summary: RunSummary) -> list[str]:
    estimators = {n: e.detection for n, e in (summary.estimators or {}).items()
                  if e.detection is not None}
    first = next(iter(estimators.values()))
    rows = []
    for i, ev in enumerate(first.events):
        cells = [f"{ev.name} {ev.kind}", f"{ev.onset_s:g}-{ev.end_s:g} s"]
        for d in estimators.values():
            e = d.events[i]
            iso = "" if e.isolated is None else ("" if e.isolated else " (not isolated)")
            alarm = "/".join(e.first_alarm) if e.first_alarm else "-"
            clear = "n/a" if e.clear_s is None else f"{1e3 * e.clear_s:.0f} ms"
            cells.append(f"{_ms(e.delay_s)}, {alarm}{iso}, clear {clear}")
        rows.append(cells)
    return table(["episode", "window", *(f"`{n}`: delay, first alarm, clear"
                                         for n in estimators)], rows)


def detection_lines(summary: RunSummary, units: dict[str, str]) -> list[str]:
    """``### Detection``: the rule, the estimators' scores, every episode's delays."""
    s = summary.detection
    if s is None:
        return []
    source = (f"thresholds from `{s.thresholds_file}`" if s.thresholds_file
              else "thresholds given in the scenario")
    calib = s.calibration or {}
    target = calib.get("target_false_alarms_per_hour")
    lines = ["### Detection", "",
             f"One rule for every estimator: statistic `{s.statistic}` of the fault estimate, "
             f"an alarm after {s.persistence} consecutive samples above the threshold; "
             f"{source}" + (f", calibrated for {target:g} false alarm(s) per hour" if target
                            else "") +
             f". Alarms before {s.arm_after_s:g} s are ignored; an alarm within "
             f"{s.clear_allowance_s:g} s after a fault ends is that fault's, any other is "
             "false (docs/diagnosis.md).", ""]
    lines += _overview(summary, units)
    if any(e.detection is not None and e.detection.events
           for e in (summary.estimators or {}).values()):
        lines += ["Per fault episode (delay from the onset to the first alarm; the channel "
                  "that alarmed first; time to clear after the fault ends):", ""]
        lines += _events(summary)
    if s.passed is not None:
        verdict = "held" if s.passed else f"failed: {s.failure}"
        lines += [f"Detection bounds on {', '.join(s.judged)}: {verdict}.", ""]
    return lines
