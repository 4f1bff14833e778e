"""Cost per sample of the paper scenario's estimators, measured side by side (not a test).

Goal (issue 16): the EKF at most 2x the T-S observer's cost per sample in the same run.
One simulation of the default scenario, then ``--rounds`` rounds in which the T-S
observer, the EKF and the Kalman filter each filter the same record once, in turn, so
that a shared machine's load falls on all three alike.  Prints, per estimator, the best
and the median wall time per sample (``time.perf_counter``, what the summary's
``cost_per_sample_us`` measures) and the best CPU time per sample
(``time.process_time``), the EKF's ratios to the T-S observer, and the load average.

    python benchmarks/bench_estimators.py [--rounds 7]

``TESTBED_LOOPS=numpy`` measures the numpy loops instead of the compiled ones
(docs/estimators.md, "Compiled loops").

Measured 2026-12-16 at 21:24 (load 1.3; the machine ran ~1.6x slower than in the morning),
us per sample, best wall: compiled loops (9 rounds) ts 0.2, ekf 1.2, kalman 0.1, ekf / ts
6.9 (median 6.7): the goal is **not met**, because the EKF does ~10x the T-S observer's
arithmetic a sample (RK4 with four substeps and 16 sines and cosines, the Jacobian, the
Joseph-form covariance: ~2 300 multiply-adds against ~190), and compiled code costs what
its arithmetic costs.  numpy loops in the same minute (5 rounds): ts 18.9, ekf 34.5,
kalman 8.5, ekf / ts 1.83 (this morning at load 3: 11.5, 21.8, 5.0, 1.89).  At 21:29, the
machine steady again (load 1.0-1.3): compiled 0.2, 1.2, 0.1 (6.9x), numpy 11.0, 21.4, 4.9
(1.95x).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

# as the CLI does (testbed/cli/__init__.py): OpenBLAS on one thread, set before numpy loads
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from testbed.estimators.registry import make
from testbed.run.build import build, design_observer
from testbed.run.simulate import simulate
from testbed.scenario import load_scenario


def _estimators(scenario, built, trace) -> dict:
    """The T-S observer with the scenario's gains, and the scenario's baselines."""
    context = built.context
    gains = design_observer(scenario, built.model, params=built.params).gains
    ests = {"ts": make("ts", context, {"gains": gains, "weights": None}, field="observer")}
    for spec in built.estimators:
        ests[spec.name] = make(spec.cls, context, spec.settings, field=spec.field)
    return ests


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    scenario = load_scenario("paper")
    built = build(scenario)
    trace = simulate(scenario, built.plant)
    ests = _estimators(scenario, built, trace)
    n = trace.t.size
    wall = {name: [] for name in ests}
    cpu = {name: [] for name in ests}
    for _ in range(args.rounds):
        for name, est in ests.items():
            c0, w0 = time.process_time(), time.perf_counter()
            est.run(trace.u, trace.y)
            wall[name].append((time.perf_counter() - w0) / n * 1e6)
            cpu[name].append((time.process_time() - c0) / n * 1e6)
    print(f"load average (1, 5, 15 min): {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{n} samples, {args.rounds} rounds; us per sample")
    print(f"{'estimator':10s} {'best wall':>10s} {'median wall':>12s} {'best cpu':>10s}")
    for name in ests:
        print(f"{name:10s} {min(wall[name]):10.1f} {statistics.median(wall[name]):12.1f} "
              f"{min(cpu[name]):10.1f}")
    for name in ests:
        if name != "ts":
            print(f"{name} / ts: best wall {min(wall[name]) / min(wall['ts']):.2f}, median wall "
                  f"{statistics.median(wall[name]) / statistics.median(wall['ts']):.2f}, best cpu "
                  f"{min(cpu[name]) / min(cpu['ts']):.2f} (goal for ekf: <= 2)")


if __name__ == "__main__":
    main()
