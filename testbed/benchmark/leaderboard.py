"""The leaderboard of ``testbed benchmark``: per estimator and fault class, from the test set.

Per estimator (every estimator of the members, and ``null``: a diagnoser that always says
"no fault") and per fault class (:func:`testbed.diagnosis.classes.fault_class` of each
member, and ``all``), over the members of that class (definitions: ``docs/diagnosis.md``):

* ``delay_median_s``, ``delay_p95_s``: of the detected fault episodes' delays;
* ``missed_rate``: missed episodes / episodes; ``isolation_rate``: isolated / detected;
  ``isolation_delay_median_s``: median time to the faulty channel's own alarm;
* ``false_alarms_per_hour``: all false alarms / all fault-free time * 3600;
* ``clear_median_s``, ``clear_p95_s``: of the time to clear after each episode's end (an
  alarm that never cleared counts as infinitely slow);
* ``settle_median_s``: median of the members' slowest settle over the fault changes
  that have a band (steps, ramps' ends, intermittent pulses; a member that never settled
  counts as infinitely slow, ``never_settled`` is their fraction; members without such
  a change, e.g. fault-free or a gain fault, do not count);
* ``steady_fa``, ``steady_fs``: median error after settling; ``cross_fa``, ``cross_fs``:
  median peak cross-coupling (the error in that fault's estimate after the other's
  changes); ``cost_us``: median cost per sample.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from testbed.diagnosis.classes import CLASSES, fault_class

__all__ = ["NULL", "aggregate", "leaderboard_markdown", "write_leaderboard"]

NULL = "null"
COLUMNS = ("estimator", "fault_class", "members", "episodes", "delay_median_s", "delay_p95_s",
           "missed_rate", "isolation_rate", "isolation_delay_median_s", "false_alarms",
           "fault_free_h",
           "false_alarms_per_hour", "clear_median_s", "clear_p95_s", "settle_median_s",
           "never_settled", "steady_fa", "steady_fs", "cross_fa", "cross_fs", "cost_us")


def _median(values) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.median(v)) if v else None


def _null_scores(result: dict) -> dict:
    n = len(result["events"])
    return {"missed": n, "false_alarms": 0, "delay_s": [None] * n, "isolated": [None] * n,
            "isolation_delay_s": [None] * n,
            "clear_s": [None] * n, "slowest_settle_s": None, "steady": {}, "cross_peak": {},
            "cost_per_sample_us": None}


def _row(name: str, cls: str, members: list[dict]) -> dict:
    scores = [m["estimators"][name] if name != NULL else _null_scores(m) for m in members]
    delays = [d for s in scores for d in s["delay_s"] if d is not None]
    episodes = sum(len(s["delay_s"]) for s in scores)
    detected = len(delays)
    isolated = sum(bool(i) for s in scores for i in s["isolated"])
    false = sum(s["false_alarms"] for s in scores)
    free_s = sum(m["fault_free_s"] for m in members)
    settles = [s["slowest_settle_s"] for s in scores if s["slowest_settle_s"] is not None]
    clears = [math.inf if c is None else c for m, s in zip(members, scores, strict=True)
              for ev, c in zip(m["events"], s["clear_s"], strict=True)
              if ev["end_s"] <= m.get("last_sample_s", math.inf)]
    real = name != NULL
    return {
        "estimator": name, "fault_class": cls, "members": len(members), "episodes": episodes,
        "delay_median_s": float(np.median(delays)) if delays else None,
        "delay_p95_s": float(np.percentile(delays, 95)) if delays else None,
        "missed_rate": (episodes - detected) / episodes if episodes else None,
        "isolation_rate": isolated / detected if detected else None,
        "isolation_delay_median_s": _median(d for s in scores
                                            for d in s.get("isolation_delay_s", [])),
        "false_alarms": false, "fault_free_h": free_s / 3600.0,
        "false_alarms_per_hour": false / free_s * 3600.0 if free_s > 0 else None,
        "clear_median_s": float(np.median(clears)) if real and clears else None,
        # "higher": an order statistic, so that a never-cleared (infinite) one stays inf
        "clear_p95_s": (float(np.percentile(clears, 95, method="higher"))
                        if real and clears else None),
        "settle_median_s": float(np.median(settles)) if real and settles else None,
        "never_settled": (sum(math.isinf(s) for s in settles) / len(settles)
                          if real and settles else None),
        **{f"steady_{f}": _median(s["steady"].get(f) for s in scores) for f in ("fa", "fs")},
        **{f"cross_{f}": _median(s["cross_peak"].get(f) for s in scores) for f in ("fa", "fs")},
        "cost_us": _median(s["cost_per_sample_us"] for s in scores),
    }


def aggregate(classes: dict[int, str], results: dict[int, dict]) -> list[dict]:
    """Leaderboard rows per estimator and class (module docstring), ``all`` first."""
    estimators = list(next(iter(results.values()))["estimators"]) + [NULL]
    present = [c for c in CLASSES if c in set(classes.values())]
    rows = []
    for cls in ["all", *present]:
        members = [results[i] for i in sorted(results) if cls == "all" or classes[i] == cls]
        rows += [_row(name, cls, members) for name in estimators]
    return rows


def _fmt(value, spec: str = ".3g", scale: float = 1.0, unit: str = "") -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float) and math.isinf(value):
        return "never"
    return f"{value * scale:{spec}}{unit}"


def _table(rows: list[dict], cells) -> list[str]:
    header = list(cells)
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(fn(r) for fn in cells.values()) + " |" for r in rows]
    return out + [""]


_OVERALL = {
    "estimator": lambda r: f"`{r['estimator']}`",
    "delay median": lambda r: _fmt(r["delay_median_s"], ".0f", 1e3, " ms"),
    "delay p95": lambda r: _fmt(r["delay_p95_s"], ".0f", 1e3, " ms"),
    "missed": lambda r: _fmt(r["missed_rate"], ".1f", 100, " %"),
    "isolated": lambda r: _fmt(r["isolation_rate"], ".1f", 100, " %"),
    "isolation delay": lambda r: _fmt(r["isolation_delay_median_s"], ".0f", 1e3, " ms"),
    "false alarms / h": lambda r: _fmt(r["false_alarms_per_hour"], ".3g"),
    "clear median": lambda r: _fmt(r["clear_median_s"], ".0f", 1e3, " ms"),
    "clear p95": lambda r: _fmt(r["clear_p95_s"], ".0f", 1e3, " ms"),
    "settle median": lambda r: _fmt(r["settle_median_s"], ".3g", unit=" s"),
    "steady fa": lambda r: _fmt(r["steady_fa"], ".2g", unit=" V"),
    "steady fs": lambda r: _fmt(r["steady_fs"], ".2g", unit=" rad"),
    "cross fa": lambda r: _fmt(r["cross_fa"], ".2g", unit=" V"),
    "cross fs": lambda r: _fmt(r["cross_fs"], ".2g", unit=" rad"),
    "µs/sample": lambda r: _fmt(r["cost_us"], ".2g"),
}
_PER_CLASS = _OVERALL


def _cpu_text(meta: dict) -> str:
    cpu = meta.get("cpu_s") or {}
    if not cpu.get("test"):
        return ""
    return (f" CPU time of the members: calibration {cpu.get('calibration') or 0:.0f} s, "
            f"test set {cpu['test']:.0f} s.")


def leaderboard_markdown(rows: list[dict], meta: dict) -> str:
    """``leaderboard.md``: the overall table, then detection per fault class."""
    overall = [r for r in rows if r["fault_class"] == "all"]
    lines = ["# Fault-diagnosis leaderboard", "",
             f"Computed on the **test set** `{meta['test_set']}` ({meta['members']} members), "
             f"thresholds calibrated on `{meta['calibration']}` (fault-free design "
             "conditions, never the test members) for 1 false alarm per hour. "
             "Definitions: docs/diagnosis.md. `null` always says \"no fault\"." +
             _cpu_text(meta), "",
             "## All fault classes", ""]
    lines += _table(overall, _OVERALL)
    lines += ["## Detection per fault class", ""]
    for cls in dict.fromkeys(r["fault_class"] for r in rows if r["fault_class"] != "all"):
        c = CLASSES[cls]
        where = "within" if c.within_assumption_2 else "beyond"
        lines += [f"### {c.title} (`{cls}`, {where} Assumption 2)", "",
                  f"Scored against {c.scored_against}.", ""]
        lines += _table([r for r in rows if r["fault_class"] == cls], _PER_CLASS)
    return "\n".join(lines).rstrip() + "\n"


def write_leaderboard(test, results: dict[int, dict], out: Path, meta: dict) -> dict:
    """Write ``leaderboard.md``, ``leaderboard.parquet`` and ``plots/`` into ``out``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    classes = {m.index: fault_class(m.scenario.faults) for m in test.members}
    rows = aggregate(classes, results)
    out.mkdir(parents=True, exist_ok=True)
    table = pa.table({c: [r[c] for r in rows] for c in COLUMNS})
    pq.write_table(table, out / "leaderboard.parquet")
    (out / "leaderboard.md").write_text(leaderboard_markdown(rows, meta))
    from testbed.benchmark.plots import write_plots

    write_plots(classes, results, rows, out / "plots")
    return {"rows": rows, "classes": classes, "meta": meta}
