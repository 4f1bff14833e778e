"""Cost of the plant API over a bare MuJoCo loop (a timing, not a test).

The default run is 80 s of simulation: 80 000 RK4 steps of 1 ms, sampled every 12 steps
(6 667 samples).  The bare loop calls ``mj_step`` 80 000 times; the plant loop drives
:class:`testbed.plant.FlexibleJointPlant` as the runner does, with ``set_input``,
``advance(12)`` and ``descriptor_state`` at every sample.  Target: ratio <= about 3.

Run: ``python benchmarks/bench_physics.py [--repeats N]``.
"""

from __future__ import annotations

import argparse
import math
import time

import mujoco

from testbed.plant import DEFAULT_MJCF, FlexibleJointPlant

N_STEPS = 80_000
STEPS_PER_SAMPLE = 12


def _input(t: float) -> float:
    return 0.5 * math.sin(0.5 * t) + 0.2 * math.sin(1.3 * t)


def bare_loop() -> float:
    """Seconds for N_STEPS bare ``mj_step`` calls with a fresh input every 12 steps."""
    model = mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF))
    data = mujoco.MjData(model)
    start = time.perf_counter()
    for i in range(N_STEPS):
        if i % STEPS_PER_SAMPLE == 0:
            data.ctrl[0] = _input(data.time)
        mujoco.mj_step(model, data)
    return time.perf_counter() - start


def bare_loop_nstep() -> float:
    """Seconds for the same horizon as ``mj_step(model, data, 12)`` per sample (no wrapper)."""
    model = mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF))
    data = mujoco.MjData(model)
    start = time.perf_counter()
    for _ in range(math.ceil(N_STEPS / STEPS_PER_SAMPLE)):
        data.ctrl[0] = _input(data.time)
        mujoco.mj_step(model, data, STEPS_PER_SAMPLE)
    return time.perf_counter() - start


def plant_loop() -> float:
    """Seconds for the same horizon through the plant API."""
    plant = FlexibleJointPlant()
    n_samples = math.ceil(N_STEPS / STEPS_PER_SAMPLE)
    start = time.perf_counter()
    for k in range(n_samples):
        t = k * STEPS_PER_SAMPLE * plant.timestep
        plant.set_input(_input(t), 0.0)
        plant.descriptor_state()
        plant.advance(STEPS_PER_SAMPLE)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="best of N (default 3)")
    args = parser.parse_args()
    bare = min(bare_loop() for _ in range(args.repeats))
    bare12 = min(bare_loop_nstep() for _ in range(args.repeats))
    plant = min(plant_loop() for _ in range(args.repeats))
    print(f"bare mj_step loop, {N_STEPS} RK4 steps: {bare:.3f} s")
    print(f"bare mj_step(nstep=12) loop, same horizon: {bare12:.3f} s")
    print(f"plant API, {math.ceil(N_STEPS / STEPS_PER_SAMPLE)} samples x {STEPS_PER_SAMPLE} "
          f"steps:  {plant:.3f} s")
    print(f"ratio plant / bare: {plant / bare:.2f}")


if __name__ == "__main__":
    main()
