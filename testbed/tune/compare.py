"""The held-out comparison: tuned estimators on every member of a test set, one table.

Every member of the test set (a sweep file, ``scenarios/benchmark/test.toml``) runs once
with every estimator at its tuned settings (the T-S observer's as ``[observer]`` fields,
the others as ``[estimator_settings.<name>]``), on the sweep executors; per estimator the
table gives the median and the worst over the members of the slowest settle time, the
errors after settling of ``fa`` and ``fs``, the peak cross-coupling both ways (the peak
``fa`` error within ``transient_s`` of an ``fs`` event, and the reverse), the objective
of the tune (:mod:`testbed.tune.objective`) and the cost per sample.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import tomllib
from pathlib import Path
from typing import Any

from testbed.report.pareto import ParetoPoint
from testbed.scenario import Scenario, scenario_from_data
from testbed.sweep.executors import open_executor
from testbed.sweep.spec import Sweep
from testbed.tune.objective import Objective, member_objective, member_terms
from testbed.tune.space import observer_fields
from testbed.tune.worker import evaluate_all

__all__ = ["COLUMNS", "compare", "markdown_table", "pareto_points", "read_settings", "summarise",
           "with_settings"]

#: (key, header, unit) of the table's columns.
COLUMNS = (("settle", "slowest settle", "s"), ("settle_fa", "slowest fa-event settle", "s"),
           ("settle_fs", "slowest fs-event settle", "s"), ("steady_fa", "fa after settling", "V"),
           ("steady_fs", "fs after settling", "rad"), ("cross_fa", "fa peak after fs event", "V"),
           ("cross_fs", "fs peak after fa event", "rad"), ("objective", "objective", ""),
           ("cost", "cost per sample", "us"))


def read_settings(path: Path) -> dict[str, Any]:
    """A settings file's ``[settings]`` table (``[provenance]`` left out)."""
    return dict(tomllib.loads(Path(path).read_text()).get("settings", {}))


def with_settings(scenario: Scenario, settings: dict[str, dict]) -> Scenario:
    """``scenario`` with every estimator of ``settings`` (name -> settings): ``ts`` into
    ``[observer]``, the others as its baselines with ``[estimator_settings]``."""
    data = scenario.model_dump(mode="json", exclude={"path"})
    data["observer"] = observer_fields(data["observer"], settings.get("ts", {}))
    others = [n for n in settings if n != "ts"]
    data["baselines"] = others
    data["estimator_settings"] = {n: dict(settings[n]) for n in others if settings[n]}
    return scenario_from_data(data, scenario.path)


def compare(test: Sweep, settings: dict[str, dict], *, executor: str = "local",
            workers: int | None = None, address: str | None = None) -> list[dict]:
    """Run every test member with the tuned ``settings``; per member, name -> metrics
    (:func:`testbed.tune.objective.member_metrics`), in member order."""
    names = ["ts", *[n for n in settings if n != "ts"]]
    scenarios = [with_settings(m.scenario, settings) for m in test.members]
    with open_executor(executor, workers, address) as ex:
        futures = [ex.submit(evaluate_all, s, names) for s in scenarios]
        cf.wait(futures)
        return [f.result() for f in futures]


def _member_row(metrics: dict, obj: Objective) -> dict[str, float]:
    """One member's figures for one estimator (inf: never settled or failed)."""
    if metrics.get("failure") is not None:  # the worst on every figure but the cost
        return {**{key: math.inf for key, _, _ in COLUMNS}, "cost": math.nan, "failed": 1,
                "settled": (0, 0)}
    settles = [e["settle_time_s"] for e in metrics["events"]]
    by = {c: [e["settle_time_s"] for e in metrics["events"] if e["name"] == c]
          for c in ("fa", "fs")}
    cross = {c: max((e["peak_error"][c] for e in metrics["events"] if e["name"] != c
                     and e["peak_error"].get(c) is not None), default=math.nan)
             for c in ("fa", "fs")}
    steady = {c: metrics["steady"].get(c) for c in ("fa", "fs")}
    return {"settle": _slowest(settles), "settle_fa": _slowest(by["fa"]),
            "settle_fs": _slowest(by["fs"]),
            "settled": (sum(v is not None for v in settles), len(settles)),
            "steady_fa": math.inf if steady["fa"] is None else steady["fa"],
            "steady_fs": math.inf if steady["fs"] is None else steady["fs"],
            "cross_fa": cross["fa"], "cross_fs": cross["fs"],
            "objective": member_objective(metrics, obj),
            "cost": metrics.get("cost_per_sample_us") or math.nan, "failed": 0}


def _slowest(settles: list[float | None]) -> float:
    """The largest settle time (inf if one never settled; nan without events)."""
    if not settles:
        return math.nan
    return math.inf if None in settles else max(settles)


def _median_or_nan(values: list[float]) -> float:
    return _median(values) if values else math.nan


def pareto_points(results: dict[str, list[dict]], obj: Objective | None = None
                  ) -> list[ParetoPoint]:
    """One point per label of ``results`` (label -> one metrics dict per member, those of
    :func:`testbed.tune.objective.member_metrics`) for
    :func:`testbed.report.pareto.pareto_figure`: over the members that ran, the median of
    each member's slowest settle time (an event that never settled: the time to the next
    event, :func:`~testbed.tune.objective.member_terms`), the median settle time of the
    events that settled, and the median of each cross-coupling peak."""
    obj = Objective() if obj is None else obj
    out = []
    for label, members in results.items():
        ok = [m for m in members if m.get("failure") is None]
        terms = [member_terms(m, obj) for m in ok]
        settled = [e["settle_time_s"] for m in ok for e in m["events"]
                   if e["settle_time_s"] is not None]
        cross = {c: [v for m in ok if (v := _cross(m, c)) is not None] for c in ("fa", "fs")}
        out.append(ParetoPoint(
            label, _median_or_nan([t["settle"] for t in terms if t is not None]),
            _median_or_nan(cross["fa"]), _median_or_nan(cross["fs"]),
            len(members) - len(ok), _median_or_nan(settled),
            (len(settled), sum(len(m["events"]) for m in ok))))
    return out


def _cross(metrics: dict, channel: str) -> float | None:
    peaks = [e["peak_error"][channel] for e in metrics["events"] if e["name"] != channel
             and e["peak_error"].get(channel) is not None]
    return max(peaks) if peaks else None


def _median(values: list[float]) -> float:
    v = sorted(values)
    n = len(v)
    return v[n // 2] if n % 2 else (v[n // 2 - 1] + v[n // 2]) / 2


def summarise(results: list[dict], obj: Objective) -> dict[str, dict[str, tuple[float, float]]]:
    """Per estimator and column: ``(median, worst)`` over the members (worst = largest; a
    failed member counts as the worst but for the cost); ``failed``: ``(failed, members)``;
    ``settled``: ``(events that settled, events)`` over all members."""
    out: dict[str, dict[str, tuple[float, float]]] = {}
    for name in results[0]:
        rows = [_member_row(r[name], obj) for r in results]
        out[name] = {"failed": (sum(row["failed"] for row in rows), len(rows)),
                     "settled": (sum(row["settled"][0] for row in rows),
                                 sum(row["settled"][1] for row in rows))}
        for key, _, _ in COLUMNS:
            values = [row[key] for row in rows if not math.isnan(row[key])]
            out[name][key] = ((_median(values), max(values)) if values
                              else (math.nan, math.nan))
    return out


def _cell(v: float) -> str:
    if math.isinf(v):
        return "never" if v > 0 else "-"
    return "-" if math.isnan(v) else f"{v:.3g}"


def markdown_table(summary: dict[str, dict[str, tuple[float, float]]]) -> str:
    """The table: one row per estimator, ``median / worst`` per column, failed runs."""
    head = ("| estimator | " + " | ".join(f"{h} ({u})" if u else h for _, h, u in COLUMNS)
            + " | events settled | failed runs |")
    lines = [head, "|---" * (len(COLUMNS) + 3) + "|"]
    for name, cols in summary.items():
        cells = [f"{_cell(cols[k][0])} / {_cell(cols[k][1])}" for k, _, _ in COLUMNS]
        failed, members = cols["failed"]
        settled, events = cols["settled"]
        lines.append(f"| {name} | " + " | ".join(cells)
                     + f" | {settled} of {events} | {failed} of {members} |")
    return "\n".join(lines) + "\n"
