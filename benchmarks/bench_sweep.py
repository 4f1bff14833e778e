"""Cost of a sweep: 100 members of the 80 s paper scenario on 2 workers (not a test).

Goals (issue 7, section 4): 100 members in at most 60 s on 2 cores, and one member at
most 1.5x a bare MuJoCo loop of the same 80 000 physics steps. Prints the sweep's wall
time, members per second, and one member's cost (the median of the members' own
``wall_s``) against the bare loop measured in the same run. The members differ in the
first actuator fault's magnitude (seeded samples): one nominal model, one synthesis key.

    python benchmarks/bench_sweep.py [--members 100] [--workers 2] [--executor local]
                                     [--set "baselines = []"]

``--set`` adds a TOML line to the sweep's ``[set]`` table (fixed for every member), e.g.
to measure the members without the baseline estimators.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

import mujoco

from testbed.scenario import load_scenario
from testbed.sweep import load_sweep
from testbed.sweep_run import run_sweep

SWEEP = """scenario = "paper"
[sample]
members = {members}
seed = 0
"faults.0.magnitude" = {{ low = 0.2, high = 0.4 }}
"""


def bare_loop(n_steps: int) -> float:
    """``n_steps`` RK4 steps of the paper's MJCF with a constant ctrl, best of 3 (s)."""
    model = mujoco.MjModel.from_xml_path(str(load_scenario("paper").mjcf_path()))
    data = mujoco.MjData(model)
    best = float("inf")
    for _ in range(3):
        mujoco.mj_resetData(model, data)
        data.ctrl[:] = 0.3
        t0 = time.perf_counter()
        for _ in range(n_steps):
            mujoco.mj_step(model, data)
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--members", type=int, default=100)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--executor", choices=["local", "dask", "ray"], default="local")
    parser.add_argument("--set", action="append", default=[], metavar="TOML_LINE",
                        help='a field fixed for every member, e.g. "baselines = []"')
    args = parser.parse_args()
    scenario = load_scenario("paper")
    n_steps = scenario.n_samples * scenario.steps_per_sample
    bare = bare_loop(n_steps)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        fixed = "".join(f"{line}\n" for line in args.set)
        path.write_text(SWEEP.format(members=args.members) + ("[set]\n" + fixed if fixed else ""))
        sweep = load_sweep(path)
        t0 = time.perf_counter()
        outcome = run_sweep(sweep, Path(tmp) / "out", executor=args.executor,
                            workers=args.workers, progress=True, report=False)
        wall = time.perf_counter() - t0
    member_s = [r["wall_s"] for r in outcome.rows]
    median = statistics.median(member_s)
    print(f"load average (1, 5, 15 min)       : {', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if args.set:
        print(f"fixed for every member            : {'; '.join(args.set)}")
    print(f"bare MuJoCo loop, {n_steps} RK4 steps: {bare:.3f} s")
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
