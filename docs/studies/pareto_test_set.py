"""The Pareto figure of issue 17 on the held-out test set (README section 9).

Runs every member of ``scenarios/benchmark/test.toml`` (never used for tuning) once per
T-S design and once with the tuned filters, then draws
:func:`testbed.report.pareto.pareto_figure` (median slowest settle time against the median
peak cross-coupling, both directions) and writes the points and the comparison table::

    python docs/studies/pareto_test_set.py [--workers 2]

Outputs: ``docs/figures/pareto_test_set.png``, ``.md`` (the points and the tables) and
``.json`` (the points).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path

from testbed.report.pareto import pareto_figure
from testbed.scenario.load import scenario_from_data
from testbed.sweep.spec import load_sweep
from testbed.tune.compare import compare, markdown_table, pareto_points, read_settings, summarise
from testbed.tune.objective import Objective

ROOT = Path(__file__).resolve().parents[2]
TEST = ROOT / "scenarios" / "benchmark" / "test.toml"
TUNED = ROOT / "testbed" / "estimators" / "tuned"
OUT = ROOT / "docs" / "figures"

#: The T-S designs (label -> ``[observer]`` settings; ``table.key`` as the tuner writes).
DESIGNS = {
    "decay b 0.9 (paper)": {"method": "decay", "beta": 0.9, "discretisation": "euler"},
    "ts tuned (noise)": read_settings(TUNED / "ts.toml"),
    "separation b 0.97 [3,1]": {"method": "separation", "beta": 0.97,
                                "discretisation": "euler", "separation.cross": [3.0, 1.0]},
    "separation b 0.97 [3,1] zoh": {"method": "separation", "beta": 0.97,
                                    "discretisation": "zoh", "separation.cross": [3.0, 1.0]},
    "separation tuned": read_settings(TUNED / "ts_separation.toml"),
    "kalman_gains tuned": read_settings(TUNED / "ts_kalman_gains.toml"),
    "kalman_gains narrow 0.3": {f"kalman_gains.{k}": v for k, v in
                                read_settings(TUNED / "ekf.toml").items()} | {
        "method": "kalman_gains", "beta": 0.9983, "discretisation": "zoh",
        "kalman_gains.alpha": 0.999},
}

#: Designs that need the observer's model changed too (``[model]`` fields; the plant is
#: the member's own): the narrow sector of ``scenarios/paper_kalman_narrow.toml``.
MODEL_FIELDS = {"kalman_gains narrow 0.3": {"sector_rad": 0.3}}


def with_model(test, fields: dict):
    """``test`` with ``fields`` set in every member's ``[model]``."""
    if not fields:
        return test
    members = []
    for m in test.members:
        data = m.scenario.model_dump(mode="json", exclude={"path"})
        data["model"] = {**(data.get("model") or {}), **fields}
        members.append(dataclasses.replace(m, scenario=scenario_from_data(data, m.scenario.path)))
    return dataclasses.replace(test, members=tuple(members))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    test, obj = load_sweep(TEST), Objective()
    load, t0 = os.getloadavg()[0], time.perf_counter()
    results, tables = {}, []
    filters = compare(test, {"ts": DESIGNS["decay b 0.9 (paper)"], "ekf": {}, "kalman": {}},
                      workers=args.workers)
    for label, settings in DESIGNS.items():
        runs = filters if label.startswith("decay") else compare(
            with_model(test, MODEL_FIELDS.get(label, {})), {"ts": settings},
            workers=args.workers)
        results[label] = [r["ts"] for r in runs]
        tables.append(f"**{label}**: `{settings}`\n\n"
                      + markdown_table(summarise([{"ts": r["ts"]} for r in runs], obj)))
    for name in ("ekf", "kalman"):
        results[f"{name} tuned"] = [r[name] for r in filters]
    tables.append("**tuned filters**\n\n" + markdown_table(summarise(
        [{k: r[k] for k in ("ekf", "kalman")} for r in filters], obj)))
    points = pareto_points(results, obj)
    (OUT / "pareto_test_set.json").write_text(json.dumps(
        [dataclasses.asdict(p) for p in points], indent=1) + "\n")
    pareto_figure(points, OUT / "pareto_test_set.png",
                  f"held-out test set ({len(test.members)} members): medians; in brackets "
                  "the events that settled", x="settled_median_s")
    wall = time.perf_counter() - t0
    rows = ["| design | median slowest settle (s) | median settle of the events that "
            "settled (s) | events settled | median fa peak after fs (V) | median fs peak "
            "after fa (rad) | failed runs |", "|---|---|---|---|---|---|---|"]
    rows += [f"| {p.label} | {p.settle_s:.3g} | {p.settled_median_s:.3g} | "
             f"{p.settled[0]} of {p.settled[1]} | {p.cross_fa:.3g} | {p.cross_fs:.3g} | "
             f"{p.failed} |" for p in points]
    (OUT / "pareto_test_set.md").write_text(
        "# Pareto points on the held-out test set\n\nWritten by "
        "`python docs/studies/pareto_test_set.py` "
        f"({wall:.0f} s on {args.workers} workers, load {load:.1f} at the start).\n\n"
        + "\n".join(rows) + "\n\n" + "\n".join(tables))
    print(f"{OUT / 'pareto_test_set.png'}: {wall:.0f} s")


if __name__ == "__main__":
    main()
