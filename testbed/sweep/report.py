"""``sweep.md``: pass rate, failure reasons, quantiles of the metrics, pass rate per value.

Failure reasons are grouped with their measured values elided (:func:`reason_class`):
"fa onset at 15 s: settled in ... s (bound 0.3 s)".

Statistics are computed from the rows alone (:func:`pass_rates`, :func:`quantiles`); a
settle time that is missing (the estimate never settled) is counted, not averaged.
"""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import numpy as np

from testbed.sweep.spec import Sweep

__all__ = ["QUANTILES", "metric_columns", "pass_rates", "quantiles", "reason_class",
           "write_markdown"]

QUANTILES = (0.0, 0.05, 0.5, 0.95, 1.0)
METRIC_PREFIXES = ("settle_s.", "error_after_settling.", "bias.", "ts.peak_transient_error.",
                   "wall_s")
MAX_VALUES_PER_TABLE = 20  # a varied column with more distinct values gets no per-value table


def metric_columns(rows: list[dict]) -> list[str]:
    """The numeric metric columns present in the rows, in first-seen order."""
    names = dict.fromkeys(k for r in rows for k in r)
    return [n for n in names if n.startswith(METRIC_PREFIXES)]


def quantiles(rows: list[dict], column: str) -> tuple[int, list[float] | None]:
    """Rows without a value in ``column``, and the :data:`QUANTILES` of the others."""
    values = np.array([r[column] for r in rows if r.get(column) is not None], dtype=float)
    missing = len(rows) - values.size
    return missing, (list(np.quantile(values, QUANTILES)) if values.size else None)


def pass_rates(rows: list[dict], column: str) -> list[tuple[object, int, int]]:
    """``(value, members, passed)`` per distinct value of a varied column, sorted."""
    count, passed = Counter(), Counter()
    for r in rows:
        count[r[column]] += 1
        passed[r[column]] += bool(r["pass"])
    return [(v, count[v], passed[v]) for v in sorted(count, key=lambda v: (str(type(v)), v))]


def reason_class(reason: str) -> str:
    """A failure reason with its measured value elided, so that like failures group."""
    return re.sub(r"(settled in|after settling) [-+0-9.e]+", r"\1 ...", reason)


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def _quantile_table(rows: list[dict]) -> list[str]:
    head = " | ".join(f"q{q:g}" if 0 < q < 1 else ("min" if q == 0 else "max")
                      for q in QUANTILES)
    lines = [f"| metric | missing | {head} |", "|---|---|" + "---|" * len(QUANTILES)]
    for column in metric_columns(rows):
        missing, qs = quantiles(rows, column)
        cells = " | ".join(_fmt(x) for x in qs) if qs else " | ".join("" for _ in QUANTILES)
        lines.append(f"| `{column}` | {missing} | {cells} |")
    return lines


def _per_value_tables(sweep: Sweep, rows: list[dict]) -> list[str]:
    lines = []
    for column in sweep.varied:
        rates = pass_rates(rows, column)
        if len(rates) > MAX_VALUES_PER_TABLE:
            continue
        lines += ["", f"### Pass rate by `{column}`", "", "| value | members | passed | rate |",
                  "|---|---|---|---|"]
        lines += [f"| {v} | {n} | {p} | {p / n:.0%} |" for v, n, p in rates]
    return lines


def write_markdown(sweep: Sweep, rows: list[dict], path: Path) -> Path:
    """Write ``sweep.md`` for the finished rows of ``sweep``."""
    n = len(rows)
    passed = sum(bool(r["pass"]) for r in rows)
    met = sum(bool(r["meets_expectation"]) for r in rows)
    reasons = Counter(reason_class(r["failure"]) for r in rows if r.get("failure"))
    lines = [
        f"# Sweep `{sweep.name}`", "",
        *([sweep.description, ""] if sweep.description else []),
        f"Base scenario `{sweep.base_path.name}`; varied: "
        f"{', '.join(f'`{c}`' for c in sweep.varied) or 'nothing'}.", "",
        f"- members: {n} of {len(sweep.members)}",
        f"- passed: {passed} ({passed / n:.1%})" if n else "- passed: 0",
        f"- met their expectation: {met} of {n}",
        "", "## Why members failed", "",
    ]
    lines += [f"- {count} x {reason}" for reason, count in reasons.most_common(10)] or ["- none"]
    if len(reasons) > 10:
        lines.append(f"- ... and {len(reasons) - 10} other reasons")
    lines += ["", "## Metrics", "",
              "Quantiles over the members; *missing* counts members without a value "
              "(a settle time is missing when the estimate never settled).", ""]
    lines += _quantile_table(rows)
    lines += _per_value_tables(sweep, rows)
    lines += ["", "## Plots", "", "`plots/`: pass/fail over two varied axes "
              "(`pass_map_*.png`) and the metrics against each varied value (`metrics_*.png`)."]
    path.write_text("\n".join(lines) + "\n")
    return path
