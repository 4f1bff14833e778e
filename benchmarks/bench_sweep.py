"""Cost of a sweep: 100 members of the 80 s paper scenario on 2 workers (not a test).

Goals (issue 7, section 4): 100 members in at most 60 s on 2 cores, and one member at
most 1.5x a bare MuJoCo loop of the same 80 000 physics steps. Prints the sweep's wall
time, members per second, and one member's cost (the median of the members' own
``wall_s``) against the bare loop measured in the same run. The members differ in the
first actuator fault's magnitude (seeded samples): one nominal model, one synthesis key.
The paper scenario's baselines (EKF, Kalman) are off unless ``--with-baselines``.

    python benchmarks/bench_sweep.py [--members 100] [--workers 2] [--executor local]

Measured 2026-12-16 at 21:28 with the compiled loops on a steady machine (load 0.7-1.4),
``--with-baselines``: 29.2 s, member median 0.519 s = 1.14x the bare loop (0.457 s before
and after).  At 21:21-21:24, 100 members on 2 local workers (load 1.3-1.6), three runs
``--with-baselines``: 31.1, 32.0 and 33.8 s; member median 0.82x,
1.31x and 1.45x the bare loop (which took 0.46-0.69 s: the machine's speed drifts, so the
third run also times it after the sweep and takes the faster); T-S only: 32.5 s, 1.31x.
Two members share the two cores with the sweep's own process, so a member here costs more
than alone (``bench_run.py``: 1.05x).  Before the compiled loops: 44.8 s and a median
member of 1.78x (load 1.4); at d7aec22, 85.7 s.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

# as the CLI does (testbed/cli/__init__.py): OpenBLAS on one thread, set before numpy loads
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from bench_run import bare_loop  # benchmarks/ is on the path when run as a script

from testbed.scenario import load_scenario
from testbed.sweep.run import run_sweep
from testbed.sweep.spec import load_sweep

SWEEP = """scenario = "paper"
[set]
baselines = {baselines}
[sample]
members = {members}
seed = 0
"faults.0.magnitude" = {{ low = 0.2, high = 0.4 }}
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--executor", choices=["local", "dask", "ray"], default="local")
    parser.add_argument("--with-baselines", action="store_true",
                        help="also run the paper scenario's EKF and Kalman filter in every "
                        "member (the goals are for the T-S observer alone)")
    args = parser.parse_args()
    scenario = load_scenario("paper")
    n_steps = scenario.n_samples * scenario.steps_per_sample
    bare_before = bare_loop(scenario)  # the same measurement as bench_run.py
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        baselines = '["ekf", "kalman"]' if args.with_baselines else "[]"
        path.write_text(SWEEP.format(members=args.members, baselines=baselines))
        sweep = load_sweep(path)
        t0 = time.perf_counter()
        outcome = run_sweep(sweep, Path(tmp) / "out", executor=args.executor,
                            workers=args.workers, progress=True, report=False)
        wall = time.perf_counter() - t0
    # again after the sweep: this shared machine's speed drifts by tens of per cent within a
    # minute; the faster of the two is the stricter ratio
    bare_after = bare_loop(scenario)
    bare = min(bare_before, bare_after)
    member_s = [r["wall_s"] for r in outcome.rows]
    median = statistics.median(member_s)
    print(f"load average (1, 5, 15 min)       : {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"bare MuJoCo loop, {n_steps} RK4 steps: {bare:.3f} s (best of 3 before the sweep "
          f"{bare_before:.3f} s, after {bare_after:.3f} s)")
    print(f"sweep: {len(outcome.rows)} members, {args.workers} {args.executor} workers: "
          f"{wall:.1f} s wall, {len(outcome.rows) / wall:.2f} members/s (goal: 100 in <= 60 s)")
    print(f"one member (median wall_s)        : {median:.3f} s = {median / bare:.2f}x the bare "
          f"loop (goal <= 1.5x); min {min(member_s):.3f} s, max {max(member_s):.3f} s")
    print(f"parallel efficiency               : {sum(member_s) / (wall * args.workers):.0%} "
          "(sum of member times / (wall x workers))")
    print(f"passed                            : {len(outcome.rows) - outcome.failed} of "
          f"{len(outcome.rows)}")


if __name__ == "__main__":
    main()
