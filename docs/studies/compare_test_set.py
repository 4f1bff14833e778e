"""The comparison on the held-out test set (README, section 4): docs/comparison.md.

Runs every member of ``scenarios/benchmark/test.toml`` (never used for tuning) once with
each estimator at its shipped tuned settings (``testbed/estimators/tuned/<name>.toml``,
written by ``testbed tune scenarios/tune/default.toml``), and, for reference, the T-S
observer at the paper scenario's own settings (``decay``, ``beta = 0.9``, Euler) with the
filters' untuned noise rule, then writes the table of :mod:`testbed.tune.compare` (median
and worst over the members) to ``docs/comparison.md``::

    python docs/studies/compare_test_set.py [--workers 2] [--settings DIR] [--out FILE]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

from testbed.estimators.noise_rule import (
    FAULT_WALK_STD,
    MEASUREMENT_FLOOR_STD,
    TORQUE_NOISE_STD_NM,
)
from testbed.sweep.spec import load_sweep
from testbed.tune.compare import compare, markdown_table, read_settings, summarise
from testbed.tune.objective import Objective

ROOT = Path(__file__).resolve().parents[2]
TEST = ROOT / "scenarios" / "benchmark" / "test.toml"
TUNED = ROOT / "testbed" / "estimators" / "tuned"
#: The untuned rule of testbed/estimators/noise_rule.py, spelled out (whatever the defaults).
RULE = {"motor_torque_std": TORQUE_NOISE_STD_NM, "link_torque_std": TORQUE_NOISE_STD_NM,
        "fa_walk_std": FAULT_WALK_STD["fa"], "fs_walk_std": FAULT_WALK_STD["fs"],
        "measurement_floor_std": MEASUREMENT_FLOOR_STD}
#: The untuned reference: the paper's T-S settings and the filters' noise rule.
REFERENCE = {"ts": {"method": "decay", "beta": 0.9, "discretisation": "euler"},
             "ekf": RULE, "kalman": RULE}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--settings", type=Path, default=TUNED,
                        help="folder of <name>.toml settings files (default: the shipped)")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "comparison.md")
    args = parser.parse_args()
    test = load_sweep(TEST)
    tuned = {name: read_settings(args.settings / f"{name}.toml")
             for name in ("ts", "ekf", "kalman")}
    obj = Objective()
    load, t0 = os.getloadavg()[0], time.perf_counter()
    tables = {}
    for label, settings in (("tuned", tuned), ("untuned reference", REFERENCE)):
        tables[label] = markdown_table(summarise(compare(test, settings,
                                                         workers=args.workers), obj))
    wall = time.perf_counter() - t0
    args.out.write_text(_document(test, tuned, tables, wall, load, args.workers))
    print(f"{args.out}: {len(test.members)} test members, {wall:.0f} s")


def _document(test, tuned, tables, wall: float, load: float, workers: int) -> str:
    lines = [
        "# Estimators on the held-out test set",
        "",
        f"Written by `python docs/studies/compare_test_set.py`: every one of the "
        f"{len(test.members)} members of `scenarios/benchmark/test.toml` (never used for "
        "tuning; its members all differ from the design set's, tests/test_tune.py) run "
        "once per row's settings. Each cell is *median / worst* over the members; "
        "`never`: some event never settled (or the run failed) in at least that member.",
        "Columns: the slowest settle time over all fault events, over the `fa` events "
        "and over the `fs` events (to within 5 % of the step, docs/metrics.md); the "
        "errors after settling (`max_abs_error_after_settling`: at least "
        "`steady_after_s` = 5 s after every change); the peak error of one fault's "
        "estimate within `transient_s` of an event of the other (cross-coupling); the "
        "tune's objective (testbed/tune/objective.py, lower is better); the measured "
        "cost per sample; how many fault events settled at all.",
        "Every test member has a plant that differs from the model (link mass, "
        "stiffness, damping or inertia off by 5 to 10 %): a steady bias larger than the "
        "5 % band keeps many events from ever settling, for every estimator.",
        "",
        "## Tuned (the shipped settings of `testbed tune scenarios/tune/default.toml`)",
        "",
        tables["tuned"],
        "Settings: " + "; ".join(f"{n}: " + ", ".join(f"{k} = {_short(v)}" for k, v in s.items())
                                 for n, s in tuned.items()) + ".",
        "",
        "## Untuned reference (the paper's T-S settings, the filters' old noise rule)",
        "",
        tables["untuned reference"],
        f"Both tables computed in {wall:.0f} s on {workers} workers (load average "
        f"{load:.1f} at the start: costs per sample are upper figures on a shared machine).",
    ]
    return "\n".join(lines) + "\n"


def _short(v) -> str:
    return f"{v:.3g}" if isinstance(v, float) else str(v)


if __name__ == "__main__":
    main()
