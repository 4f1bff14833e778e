"""Cost of one run of the default scenario against a bare MuJoCo loop (not a test).

Targets (issue 16): ``testbed run`` of the default scenario, the whole process (imports,
synthesis, certificate, simulation, the T-S observer, the EKF and the Kalman filter,
metrics, ``record.npz``, ``summary.json`` and the Rerun recording) at most 2x the bare-loop
process (a process that imports MuJoCo and steps the same robot 80 000 times); a sweep
member with baselines at most 1.5x the bare loop.  Prints every figure and ratio, both
sides measured in one run, best of 3 (the processes alternate), the load average beside
each figure:

* the two processes, ``testbed run`` and the bare loop;
* in this process: the whole default run (``scenarios/paper.toml``), the same without the
  baselines, and a sweep member (synthesis and certificate given), with and without the
  baselines, against the bare loop in this process.

    python benchmarks/bench_run.py [--no-processes] [--repeats 3] [--against DIR]

Measured 2026-12-16 at 21:28 with the compiled loops, best of 5, on a steady machine
(load 0.4-1.1): bare-loop process 0.664 s (0.617 s with ``MUJOCO_GL=disable``),
``testbed run`` 0.923 s wall = 1.39x (1.50x), 1.22 s CPU; from an empty cache 1.86 s; in
one process, bare loop 0.462 s, default run 0.511 s = 1.11x, a sweep member with baselines
0.507 s = 1.10x.  At 21:20, best of 5 (load 1.1-1.4; the
machine's speed drifted, the bare-loop process taking 0.77-1.30 s within the run):
bare-loop process 0.891 s (0.766 s with ``MUJOCO_GL=disable``), ``testbed run`` 1.300 s
wall = 1.46x (1.70x the no-GLFW bare loop), 1.74 s CPU; from an empty cache 2.99 s.  An
earlier run (best of 3, load 0.7-1.3): 1.33x (1.52x).  In one process, best of 7 rounds
(load 1.1-1.3): bare loop 0.508 s, default run 0.679 s = 1.34x (its simulation 0.624 s:
the drift), a sweep member with baselines 0.535 s = 1.05x (best of 5 in the run before:
0.695 s = 1.44x); ts 0.2, ekf 1.4, kalman 0.1-0.2 us a sample.  Before the compiled loops
(evening, load 0.9-1.1): ``testbed run`` 1.69-2.00x, a sweep member with baselines
1.47-1.86x, the three estimators 0.26 s of it.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

# as the CLI does (testbed/cli/__init__.py): OpenBLAS on one thread, set before numpy loads
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import mujoco

from testbed.run.pipeline import run_scenario
from testbed.scenario import load_scenario


def bare_loop(scenario, repeats: int = 3) -> float:
    """The scenario's physics steps with a constant ctrl, one ``mj_step`` each, best of
    ``repeats``."""
    model = mujoco.MjModel.from_xml_path(str(scenario.mjcf_path()))
    data = mujoco.MjData(model)
    n_steps = scenario.n_samples * scenario.steps_per_sample
    best = float("inf")
    for _ in range(repeats):
        mujoco.mj_resetData(model, data)
        data.ctrl[:] = 0.3
        t0 = time.perf_counter()
        for _ in range(n_steps):
            mujoco.mj_step(model, data)
        best = min(best, time.perf_counter() - t0)
    return best


#: The bare-loop process: import MuJoCo, compile the robot, step it with a constant ctrl.
BARE_PROCESS = """import sys, mujoco
m = mujoco.MjModel.from_xml_path(sys.argv[1]); d = mujoco.MjData(m); d.ctrl[:] = 0.3
for _ in range(int(sys.argv[2])):
    mujoco.mj_step(m, d)
"""


def _load() -> str:
    return "load " + "/".join(f"{x:.1f}" for x in os.getloadavg())


def _seconds(argv: list[str], env: dict | None = None, cwd: str | None = None
             ) -> tuple[float, float]:
    """Wall time and CPU time (user + system) of a child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(argv, check=False, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env=env, cwd=cwd)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def processes(scenario, repeats: int = 3, against: str | None = None) -> None:
    """``testbed run`` (default scenario, recording on) against the bare-loop process.

    The processes alternate; best of ``repeats``; each ``testbed run`` once before (its
    design into the cache).  ``testbed run`` imports MuJoCo with ``MUJOCO_GL=disable`` (no
    GLFW: it renders nothing), so the bare loop is also timed so (the stricter ratio).
    ``against``: a checkout of another commit (e.g. ``git archive main | tar -x -C DIR``),
    whose ``testbed run`` (``PYTHONPATH=DIR``) alternates with this one's.  Every
    ``testbed run`` runs in a temporary directory (``python -m`` would import the package
    of its working directory first).  Once more at the end: ``testbed run`` on an empty
    cache directory (every LMI solved, scipy imported: the cold figure)."""
    n_steps = scenario.n_samples * scenario.steps_per_sample
    bare_argv = [sys.executable, "-c", BARE_PROCESS, str(scenario.mjcf_path()), str(n_steps)]
    no_gl = {**os.environ, "MUJOCO_GL": "disable"}
    runs = {"testbed run": {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}}
    if against is not None:
        runs[f"testbed run of {against}"] = {**runs["testbed run"], "PYTHONPATH": against}
    rows: dict[str, list] = {"bare": [], "bare, MUJOCO_GL=disable": [], **{k: [] for k in runs}}
    with tempfile.TemporaryDirectory() as tmp:
        run = [sys.executable, "-m", "testbed", "run", "--quiet", "--out"]
        for j, env in enumerate(runs.values()):  # warm-up: the design into the cache
            _seconds([*run, f"{tmp}/warm{j}"], env, tmp)
        for i in range(repeats):
            rows["bare"].append((*_seconds(bare_argv), _load()))
            rows["bare, MUJOCO_GL=disable"].append((*_seconds(bare_argv, no_gl), _load()))
            for j, (name, env) in enumerate(runs.items()):
                rows[name].append((*_seconds([*run, f"{tmp}/run{i}.{j}"], env, tmp), _load()))
        cold_env = {**runs["testbed run"], "TESTBED_CACHE_DIR": f"{tmp}/cold-cache"}
        cold = (*_seconds([*run, f"{tmp}/cold"], cold_env, tmp), _load())
    _print_processes(rows, cold, n_steps, repeats)


def _print_processes(rows: dict[str, list], cold: tuple, n_steps: int, repeats: int) -> None:
    best = {name: (min(r[0] for r in v), min(r[1] for r in v), min(v)[2])
            for name, v in rows.items()}
    for name, (wall, cpu, load) in best.items():
        print(f"{name + ' process':34s} best of {repeats}: {wall:.3f} s wall, {cpu:.3f} s CPU"
              f"  ({load})")
    for run in (name for name in best if name.startswith("testbed run")):
        run_wall, run_cpu, _ = best[run]
        for name in ("bare", "bare, MUJOCO_GL=disable"):
            wall, cpu, _ = best[name]
            print(f"  {run} / {name}: wall {run_wall / wall:.2f}, CPU {run_cpu / cpu:.2f} "
                  "(target <= 2)")
    print(f"testbed run, empty cache (cold)   : {cold[0]:.3f} s wall, {cold[1]:.3f} s CPU  "
          f"({cold[2]}); ratio {cold[0] / best['bare'][0]:.2f} to the bare loop")
    print(f"  ({n_steps} steps) every process (wall/CPU s): " + "; ".join(
        f"{name} " + ", ".join(f"{w:.2f}/{c:.2f}" for w, c, _ in v) for name, v in rows.items()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-processes", action="store_true",
                        help="only the in-process figures")
    parser.add_argument("--repeats", type=int, default=3,
                        help="processes of each kind, and rounds in process")
    parser.add_argument("--against", metavar="DIR",
                        help="also time the testbed run of the checkout in DIR, alternating")
    args = parser.parse_args()
    scenario = load_scenario("paper")
    if not args.no_processes:
        processes(scenario, args.repeats, args.against)
    in_process(scenario, args.repeats)


def in_process(scenario, rounds: int = 3) -> None:
    """The run's parts in this process against the bare loop in this process: ``rounds``
    rounds, each timing every variant once in turn (a shared machine's load falls on all
    alike), the best of each kept."""
    alone = load_scenario("paper", baselines=[])
    first = run_scenario(alone)  # warm-up (imports, solver first call); its design is reused
    given = {"synthesis": first.synthesis, "certificate": first.certificate}
    variants = {"default run (ts + ekf + kalman)": lambda: run_scenario(scenario),
                "the same without baselines": lambda: run_scenario(alone),
                "a sweep member (design reused, ts)": lambda: run_scenario(alone, **given),
                "a sweep member with baselines": lambda: run_scenario(scenario, **given)}
    best = dict.fromkeys(["bare", *variants], float("inf"))
    for _ in range(rounds):
        best["bare"] = min(best["bare"], bare_loop(scenario, repeats=1))
        for name, run in variants.items():
            t0 = time.perf_counter()
            result = run()
            seconds = time.perf_counter() - t0
            if name.startswith("default") and seconds < best[name]:
                whole = result  # the best round's summary: its simulation and estimators
            best[name] = min(best[name], seconds)
    bare = best.pop("bare")
    n_steps = scenario.n_samples * scenario.steps_per_sample
    print(f"bare MuJoCo loop in process, {n_steps} RK4 steps: {bare:.3f} s  ({_load()}); "
          f"best of {rounds} rounds")
    timing = whole.summary.timing
    for name, seconds in best.items():
        target = " (target <= 1.5)" if name.endswith("with baselines") else ""
        print(f"{name:37s}: {seconds:.3f} s  ratio {seconds / bare:.2f}{target}")
        if name.startswith("default"):
            print(f"  simulation                         : {timing.simulate_s:.3f} s  "
                  f"ratio {timing.simulate_s / bare:.2f}")
            print(f"  synthesis (decay)                  : {timing.synthesis_s:.3f} s")
            for est, e in whole.summary.estimators.items():
                cost = e.cost_per_sample_us * scenario.n_samples * 1e-6
                print(f"  estimator {est:6s}                   : {cost:.3f} s "
                      f"({e.cost_per_sample_us:.1f} us/sample)")
    print(f"({_load()})")


if __name__ == "__main__":
    main()
