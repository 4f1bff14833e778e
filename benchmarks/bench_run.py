"""Cost of one run of the default scenario against a bare MuJoCo loop (not a test).

Targets: the whole default run at most about 3x a bare MuJoCo loop of the same physics
steps (issue 3), and one sweep member (synthesis and certificate reused, the T-S observer
alone) at most 1.5x (issue 7). Prints every figure and ratio, measured in one run, best of 3:

* the whole default run (``scenarios/paper.toml``: synthesis, its mean-value certificate,
  the simulation, the T-S observer, the EKF and the Kalman filter, metrics);
* the same without the baselines;
* a sweep member: synthesis and certificate given, no baselines.

    python benchmarks/bench_run.py
"""

from __future__ import annotations

import os
import time

import mujoco

from testbed.run.pipeline import run_scenario
from testbed.scenario import load_scenario


def bare_loop(scenario) -> float:
    """The scenario's physics steps with a constant ctrl, one ``mj_step`` each, best of 3."""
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


def best_of_3(run) -> tuple[float, object]:
    best = (float("inf"), None)
    for _ in range(3):
        t0 = time.perf_counter()
        result = run()
        best = min(best, (time.perf_counter() - t0, result), key=lambda p: p[0])
    return best


def main() -> None:
    scenario = load_scenario("paper")
    alone = load_scenario("paper", baselines=[])
    bare = bare_loop(scenario)
    first = run_scenario(alone)  # warm-up (imports, solver first call); its design is reused
    whole, result = best_of_3(lambda: run_scenario(scenario))
    no_baselines, _ = best_of_3(lambda: run_scenario(alone))
    member, _ = best_of_3(lambda: run_scenario(alone, synthesis=first.synthesis,
                                               certificate=first.certificate))
    n_steps = scenario.n_samples * scenario.steps_per_sample
    est = result.summary.estimators
    print(f"load average (1, 5, 15 min)          : "
          f"{', '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"bare MuJoCo loop, {n_steps} RK4 steps  : {bare:.3f} s")
    print(f"default run (ts + ekf + kalman)      : {whole:.3f} s  ratio {whole / bare:.2f} "
          "(target <= 3)")
    print(f"  simulation loop                    : {result.summary.timing.simulate_s:.3f} s  "
          f"ratio {result.summary.timing.simulate_s / bare:.2f}")
    print(f"  synthesis (decay)                  : {result.summary.timing.synthesis_s:.3f} s")
    for name, e in est.items():
        cost = e.cost_per_sample_us * scenario.n_samples * 1e-6
        print(f"  estimator {name:6s}                   : {cost:.3f} s "
              f"({e.cost_per_sample_us:.1f} us/sample)")
    print(f"the same without baselines           : {no_baselines:.3f} s  ratio "
          f"{no_baselines / bare:.2f}")
    print(f"a sweep member (design reused, ts)   : {member:.3f} s  ratio {member / bare:.2f} "
          "(target <= 1.5)")


if __name__ == "__main__":
    main()
