"""Cost of the default scenario's closed loop against a bare MuJoCo loop (not a test).

Target (issue 3): the whole default run should cost no more than about 3x a bare MuJoCo
loop of the same physics steps.  Prints both and their ratio, measured in one run.

    python benchmarks/bench_run.py
"""

from __future__ import annotations

import time

import mujoco

from testbed.runner import run_scenario
from testbed.scenario import load_scenario


def bare_loop(scenario) -> float:
    """80 000 RK4 steps (for the paper scenario) with a constant ctrl, best of 3."""
    model = mujoco.MjModel.from_xml_path(str(scenario.mjcf_path()))
    data = mujoco.MjData(model)
    n_steps = scenario.n_samples * scenario.steps_per_sample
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
    scenario = load_scenario("paper")
    bare = bare_loop(scenario)
    run_scenario(scenario)  # warm-up: imports, solver first-call costs
    best = None
    for _ in range(3):
        t0 = time.perf_counter()
        result = run_scenario(scenario)
        wall = time.perf_counter() - t0
        if best is None or wall < best[0]:
            best = (wall, result.summary.timing.to_dict())
    wall, timing = best
    n_steps = scenario.n_samples * scenario.steps_per_sample
    print(f"bare MuJoCo loop, {n_steps} RK4 steps : {bare:.3f} s")
    print(f"default run (whole, best of 3)      : {wall:.3f} s  ratio {wall / bare:.2f} "
          f"(target <= 3)")
    print(f"  of which simulation loop          : {timing['simulate_s']:.3f} s  ratio "
          f"{timing['simulate_s'] / bare:.2f}")
    print(f"  of which synthesis (decay + paper) : {timing['synthesis_s']:.3f} s")


if __name__ == "__main__":
    main()
