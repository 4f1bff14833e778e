"""The plant's side of a run: MuJoCo with its sensors, sample by sample.

One sample ``k`` (time ``t_k = k T``) of :func:`simulate` does, in this order:

1. read the plant's angles and velocities at ``t_k`` and draw this sample's noise;
2. compute ``u_k`` (open loop, or the PD law on the *measured* motor angle);
3. apply ``u_k + fa_k`` to the motor (``Fa = B``; a loss of effectiveness ``a`` is the
   additive ``fa_k = -a u_k``) and read the descriptor state ``z_k``
   (the accelerations belong to ``u_k``, as in the algebraic rows of eq. 43);
4. form ``y_k = C z_k + Fs fs_k + noise``, quantise, drop (NaN) with the scenario's
   probability, or freeze the faulty channel for a stuck sensor (:class:`SensorSampler`);
5. one observer step (17) with ``(u_k, y_k)``;
6. advance the physics by ``T / dt`` steps with the input held (zero-order hold).

Step 5 never feeds back into the plant (the PD law uses measurements, not estimates), so
:func:`estimate` runs the observer over the whole record after the physics: the numbers are
those of an interleaved loop, bit for bit.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from testbed.plant.mujoco_plant import FlexibleJointPlant
from testbed.plant.signals import FaultSchedule, InputSignal, SensorSampler
from testbed.robot.parameters import STATE_NAMES
from testbed.scenario import Scenario

__all__ = [
    "PlantTrace",
    "simulate",
]


@dataclass
class PlantTrace:
    """What :func:`simulate` produced, one row per sample (see :class:`RunRecord`)."""

    t: np.ndarray
    u: np.ndarray
    z_true: np.ndarray
    y: np.ndarray
    f_true: np.ndarray
    qpos: np.ndarray
    faults: FaultSchedule
    warnings: list[str]
    simulate_s: float
    noise_std: np.ndarray
    quantisation: np.ndarray


def _progress_printer(stream) -> Callable[[float], None]:
    last = [-1]

    def show(frac: float) -> None:
        pct = int(frac * 100)
        if pct // 10 > last[0]:
            last[0] = pct // 10
            stream.write(f"\r  simulating {pct:3d} %")
            stream.flush()
            if pct >= 100:
                stream.write("\n")

    return show


def _input_value(u_sig: InputSignal, sensors: SensorSampler, plant: FlexibleJointPlant,
                 k: int, measured: np.ndarray, delay: int) -> float:
    """Steps 1-2: ``u_k``, from the measurement delivered at ``k`` for a feedback law.

    ``measured[k]`` keeps this sample's (motor angle, velocity) reading; with a
    measurement delay of ``d`` samples the law sees ``measured[k - d]`` (nothing before).
    """
    if not u_sig.closed_loop:
        return u_sig.value(k, 0.0, 0.0)
    measured[k] = sensors.control_measurement(k, plant.motor_angle(), plant.motor_velocity())
    ma, mv = measured[k - delay] if k >= delay else (np.nan, np.nan)
    return u_sig.value(k, ma, mv)


def _delayed(rows: np.ndarray, samples: int) -> np.ndarray:
    """``rows`` delivered ``samples`` later: row ``k`` is ``rows[k - samples]``, NaN before."""
    if samples == 0:
        return rows
    out = np.full_like(rows, np.nan)
    out[samples:] = rows[:-samples]
    return out


def simulate(scenario: Scenario, plant: FlexibleJointPlant, *, progress: bool = False
             ) -> PlantTrace:
    """Steps 1-4 and 6 of every sample: the plant, its input, faults and sensors.

    Parameters
    ----------
    scenario : Scenario
    plant : FlexibleJointPlant
        Reset to the scenario's initial state first.
    progress : bool
        Print a progress line on stderr.
    """
    T = scenario.sampling.sample_time_s
    N = scenario.n_samples
    t = np.arange(N) * T
    steps = scenario.steps_per_sample
    rng = np.random.default_rng(scenario.seed)
    faults = FaultSchedule.from_scenario(scenario, t)
    sensors = SensorSampler(scenario, faults, rng, STATE_NAMES)
    u_sig = InputSignal(scenario.input, t, scenario.horizon_s)
    ic = scenario.plant.initial
    plant.reset(ic.motor_angle, ic.link_angle, ic.motor_velocity, ic.link_velocity)

    z_true = np.empty((N, len(STATE_NAMES)))
    y = np.empty((N, len(sensors.outputs)))
    u = np.empty((N, 1))
    f_true = np.zeros((N, len(scenario.fault_names)))
    qpos = np.empty((N, plant.model.nq))
    perturb = scenario.plant.perturb
    y_delay, u_delay = perturb.measurement_delay_samples, perturb.input_delay_samples
    measured = np.empty((N, 2))
    show = _progress_printer(sys.stderr) if progress else None
    sim0 = time.perf_counter()
    for k in range(N):
        u[k, 0] = _input_value(u_sig, sensors, plant, k, measured, y_delay)   # 1-2
        # 3: the motor receives the input commanded u_delay samples ago (0 before).
        applied = u[k - u_delay, 0] if k >= u_delay else 0.0
        fa_k = faults.actuator_fault(k, applied)  # a loss of effectiveness: -a u
        plant.set_input(applied, fa_k)
        z_true[k] = plant.descriptor_state()
        qpos[k] = plant.qpos()
        y[k], f_true[k] = sensors.sample(k, z_true[k])                        # 4
        f_true[k, 0] = fa_k
        plant.advance(steps)                                                  # 6
        if show is not None and (k % 200 == 0 or k == N - 1):
            show((k + 1) / N)
    # The observer is told the commanded u_k and receives y_{k - d}: the delays are
    # unmodelled. f_true stays the fault acting at t_k.
    return PlantTrace(t=t, u=u, z_true=z_true, y=_delayed(y, y_delay), f_true=f_true,
                      qpos=qpos, faults=faults, warnings=plant.check_warnings(),
                      simulate_s=time.perf_counter() - sim0, noise_std=sensors.noise_std,
                      quantisation=sensors.quantisation)
