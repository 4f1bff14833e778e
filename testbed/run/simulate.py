"""The plant's side of a run: MuJoCo with its sensors, sample by sample.

One sample ``k`` (time ``t_k = k T``) of :func:`simulate` does, in this order:

1. read the plant's angles and velocities at ``t_k`` and draw this sample's noise;
2. compute ``u_k`` (open loop, or the PD law on the *measured* motor angle);
3. apply ``u_k + fa_k`` to the motor (``Fa = B``) and read the descriptor state ``z_k``
   (the accelerations belong to ``u_k``, as in the algebraic rows of eq. 43);
4. form ``y_k = C z_k + Fs fs_k + noise``, quantise, drop (NaN) with the scenario's
   probability, or freeze the faulty channel for a stuck sensor (:class:`SensorSampler`);
5. one observer step (17) with ``(u_k, y_k)``;
6. advance the physics by ``T / dt`` steps with the input held (zero-order hold).

Step 5 never feeds back into the plant (the PD law uses measurements, not estimates), so
:func:`estimate` runs the observer over the whole record after the physics: the numbers are
those of an interleaved loop, bit for bit.

Two paths give the same numbers: :func:`_loop_samples` does the steps sample by sample
(needed when ``u_k`` depends on the measurements, a PD law); :func:`_rollout_samples`,
for an open-loop input, computes every ``u_k + fa_k`` first and runs the physics of the
whole record in one ``mujoco.rollout`` (each control held over the sample's physics
steps, the zero-order hold), then samples the sensors on whole columns.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from testbed.errors import BadInputError, PlantModelError
from testbed.plant.mujoco_plant import FlexibleJointPlant
from testbed.plant.signals import FaultSchedule, InputSignal, SensorSampler
from testbed.plant.trace import PlantTrace  # defined with the plant; importable from here
from testbed.robot.parameters import STATE_NAMES
from testbed.scenario import Scenario

__all__ = [
    "PlantTrace",
    "Simulation",
    "open_plant",
    "simulate",
]


def open_plant(scenario: Scenario) -> FlexibleJointPlant:
    """The MuJoCo plant of ``[plant]``, with its ``[plant.perturb]`` applied.

    Raises
    ------
    PlantModelError
        The MJCF cannot be compiled (one line naming the scenario file and the MJCF).
    BadInputError
        A perturbation the plant refuses (its message names the field).
    """
    try:
        return FlexibleJointPlant(
            scenario.mjcf_path(),
            integrator=scenario.plant.integrator,
            timestep=scenario.plant.timestep_s,
            perturbation=scenario.plant.perturb,
        )
    except PlantModelError as exc:
        raise PlantModelError(f"{scenario.path}: plant.mjcf: {scenario.mjcf_path()}: "
                              f"{exc}") from None
    except BadInputError as exc:  # a refused perturbation; its message names the field
        raise BadInputError(f"{scenario.path}: {exc}") from None
    except ValueError as exc:  # MuJoCo's XML parser
        raise PlantModelError(f"{scenario.path}: plant.mjcf: {scenario.mjcf_path()}: {exc}") \
            from None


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


@dataclass
class _Samples:
    """The per-sample rows both paths of :func:`simulate` produce."""

    u: np.ndarray
    z_true: np.ndarray
    y: np.ndarray
    f_true: np.ndarray
    qpos: np.ndarray


@dataclass
class _Run:
    """What a run's samples are made from: signals, faults, sensors and the delays."""

    n: int
    steps: int
    n_faults: int
    faults: FaultSchedule
    sensors: SensorSampler
    u_sig: InputSignal
    y_delay: int
    u_delay: int


def _loop_samples(run: _Run, plant: FlexibleJointPlant, show) -> _Samples:
    """Steps 1-4 and 6, sample by sample (any input; a feedback law needs this)."""
    N, sensors = run.n, run.sensors
    z_true = np.empty((N, len(STATE_NAMES)))
    y = np.empty((N, len(sensors.outputs)))
    u = np.empty((N, 1))
    f_true = np.zeros((N, run.n_faults))
    qpos = np.empty((N, plant.model.nq))
    measured = np.empty((N, 2))
    for k in range(N):
        u[k, 0] = _input_value(run.u_sig, sensors, plant, k, measured, run.y_delay)  # 1-2
        # 3: the motor receives the input commanded u_delay samples ago (0 before).
        applied = u[k - run.u_delay, 0] if k >= run.u_delay else 0.0
        fa_k = run.faults.actuator_fault(k, applied)  # a loss of effectiveness: -a u
        plant.set_input(applied, fa_k)
        z_true[k] = plant.descriptor_state()
        qpos[k] = plant.qpos()
        y[k], f_true[k] = sensors.sample(k, z_true[k])                        # 4
        f_true[k, 0] = fa_k
        plant.advance(run.steps)                                              # 6
        if show is not None and (k % 200 == 0 or k == N - 1):
            show((k + 1) / N)
    return _Samples(u=u, z_true=z_true, y=y, f_true=f_true, qpos=qpos)


def _rollout_samples(run: _Run, plant: FlexibleJointPlant) -> _Samples | None:
    """Steps 1-4 and 6 of an open-loop input: the physics in one ``mujoco.rollout``
    (:meth:`FlexibleJointPlant.rollout`), the sensors on whole columns; the same numbers
    as :func:`_loop_samples` bit for bit (a test).  None when MuJoCo warned (the loop
    then runs instead)."""
    u = run.u_sig.open_loop_values()
    applied = np.zeros(run.n)  # 3: the input commanded u_delay samples ago (0 before)
    applied[run.u_delay:] = u[: run.n - run.u_delay]
    fa = run.faults.actuator_faults(applied)  # a loss of effectiveness: -a u
    rows = plant.rollout(applied, fa, run.steps)
    if rows is None:
        return None
    z_true, qpos = rows
    y, f_true = run.sensors.sample_all(z_true)                                # 4
    f_true[:, 0] = fa
    return _Samples(u=u[:, None], z_true=z_true, y=y, f_true=f_true, qpos=qpos)


def _prepare(scenario: Scenario) -> tuple[np.ndarray, _Run]:
    """The sample times and what the samples are made from (the noise drawn here)."""
    T = scenario.sampling.sample_time_s
    N = scenario.n_samples
    t = np.arange(N) * T
    rng = np.random.default_rng(scenario.seed)
    faults = FaultSchedule.from_scenario(scenario, t)
    perturb = scenario.plant.perturb
    return t, _Run(n=N, steps=scenario.steps_per_sample, n_faults=len(scenario.fault_names),
                   faults=faults, sensors=SensorSampler(scenario, faults, rng, STATE_NAMES),
                   u_sig=InputSignal(scenario.input, t, scenario.horizon_s),
                   y_delay=perturb.measurement_delay_samples,
                   u_delay=perturb.input_delay_samples)


def simulate(scenario: Scenario, plant: FlexibleJointPlant, *, progress: bool = False
             ) -> PlantTrace:
    """Steps 1-4 and 6 of every sample: the plant, its input, faults and sensors.

    An open-loop input on a plant without constraints runs in one ``mujoco.rollout``
    (:func:`_rollout_samples`); a feedback law, or a plant whose accelerations depend on a
    warm-started constraint solver, runs sample by sample (:func:`_loop_samples`).

    Parameters
    ----------
    scenario : Scenario
    plant : FlexibleJointPlant
        Reset to the scenario's initial state first.
    progress : bool
        Print a progress line on stderr.
    """
    t, run = _prepare(scenario)
    ic = scenario.plant.initial
    show = _progress_printer(sys.stderr) if progress else None
    sim0 = time.perf_counter()
    rows, path = None, "rollout"
    if not run.u_sig.closed_loop and plant.constraint_free:
        plant.reset(ic.motor_angle, ic.link_angle, ic.motor_velocity, ic.link_velocity)
        rows = _rollout_samples(run, plant)
        if rows is not None and show is not None:
            show(1.0)
    if rows is None:
        plant.reset(ic.motor_angle, ic.link_angle, ic.motor_velocity, ic.link_velocity)
        rows, path = _loop_samples(run, plant, show), "loop"
    # The observer is told the commanded u_k and receives y_{k - d}: the delays are
    # unmodelled. f_true stays the fault acting at t_k.
    return PlantTrace(t=t, u=rows.u, z_true=rows.z_true, y=_delayed(rows.y, run.y_delay),
                      f_true=rows.f_true, qpos=rows.qpos, faults=run.faults,
                      warnings=plant.check_warnings(),
                      simulate_s=time.perf_counter() - sim0,
                      noise_std=run.sensors.noise_std,
                      quantisation=run.sensors.quantisation, path=path)


class Simulation:
    """:func:`simulate` in a thread of its own, started at once; :meth:`trace` waits for it.

    MuJoCo releases the GIL while it steps (``mujoco.rollout``, ``mj_step``), so whatever
    the caller computes meanwhile that does not touch the plant (the synthesis and the
    certificate of the observer's nominal model) runs beside the physics: on two cores the
    run takes about the longer of the two instead of their sum.  The numbers are those of
    :func:`simulate` called in line (it is the same call on the same objects).
    """

    def __init__(self, scenario: Scenario, plant: FlexibleJointPlant, *,
                 progress: bool = False) -> None:
        self._result: dict[str, object] = {}
        #: ``time.perf_counter()`` when the thread was started (the run's wall clock counts
        #: from here when the caller started the physics before anything else)
        self.started_at = time.perf_counter()
        self._thread = threading.Thread(target=self._run, args=(scenario, plant, progress),
                                        name="testbed-simulate", daemon=True)
        self._thread.start()

    def _run(self, scenario: Scenario, plant: FlexibleJointPlant, progress: bool) -> None:
        try:
            self._result["trace"] = simulate(scenario, plant, progress=progress)
        except Exception as exc:  # raised in the caller's thread by trace()
            self._result["error"] = exc

    def wait(self) -> None:
        """Until the simulation has finished (the plant is the caller's again)."""
        self._thread.join()

    def trace(self) -> PlantTrace:
        """The finished simulation's trace.

        Raises
        ------
        Exception
            Whatever :func:`simulate` raised, in the caller's thread.
        """
        self.wait()
        if "error" in self._result:
            raise self._result["error"]
        return self._result["trace"]
