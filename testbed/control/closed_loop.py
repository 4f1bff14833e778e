"""The closed loop of a ``[control]`` scenario: plant, sensors, controller, feedback.

One sample ``k`` (time ``t_k = k T``) of :func:`closed_loop` does, in this order:

1. read the plant's angles and velocities at ``t_k``, and what the sensors deliver from
   them (``y_k`` of :class:`~testbed.plant.signals.SensorSampler`: fault, noise, stuck
   reading, quantisation, drop); the controller reads ``y_{k-d}`` with a measurement
   delay of ``d`` samples;
2. the feedback's ``(fa_hat_k, fs_hat_k)``: zero, the injected faults, or the fault rows
   of an estimator's ``x_{k|k-1}`` (:mod:`testbed.control.feedback`);
3. ``u_cmd_k`` from the corrected readings (eqs. C3-C4) and ``u_k = sat(u_cmd_k - fa_hat_k)``
   (C5) (:mod:`testbed.control.law`);
4. apply ``u_{k-d_u} + fa_k`` to the motor and read the descriptor state ``z_k`` and
   ``y_k``, as :func:`testbed.run.simulate.simulate` does;
5. the estimator (if any) steps on ``(u_k, y_{k-d})``: it is interleaved with the
   physics, its next estimate ``x_{k+1|k}`` exists before sample ``k + 1``;
6. advance the physics by ``T / dt`` steps with the input held.

The estimators of the run's record see the same ``u`` (the voltage sent to the motor,
after accommodation) and ``y``; run offline over them afterwards they reproduce the
in-loop estimates (the loop is causal and every estimator deterministic).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from testbed.control.feedback import FaultFeedback
from testbed.control.law import TrackingLaw, accommodated, corrected, feedforward
from testbed.plant.mujoco_plant import FlexibleJointPlant
from testbed.plant.signals import FaultSchedule, SensorSampler
from testbed.plant.trace import PlantTrace
from testbed.robot.parameters import STATE_NAMES, RobotParameters
from testbed.scenario import Scenario

__all__ = [
    "LoopTrace",
    "closed_loop",
]


@dataclass(kw_only=True)
class LoopTrace(PlantTrace):
    """One closed loop, one row per sample: the plant's fields (:class:`PlantTrace`, the
    per-sample ``path = "loop"``) and the controller's.

    Attributes
    ----------
    t, u, z_true, y, f_true, qpos, faults, warnings, simulate_s, noise_std, quantisation :
        As :class:`testbed.plant.trace.PlantTrace`; ``u`` (N, 1) is the voltage sent to
        the motor, ``u_k`` of (C5), which the estimators are told; ``y`` the outputs as
        delivered (delayed, NaN before).
    reference : (N,) ``r_k`` (C1).
    u_cmd : (N,) the controller's command before accommodation (C4).
    fa_hat, fs_hat : (N,) what the feedback gave the controller at each sample.
    link_measured : (N,) the link angle the sensors delivered to the controller (with
        the sensor fault), before correction.
    estimates : (N, 4 + nf) or None
        The in-loop estimator's ``x_{k|k-1}`` rows (None without one).
    interleaved : bool
        An estimator stepped between the physics samples.
    """

    reference: np.ndarray
    u_cmd: np.ndarray
    fa_hat: np.ndarray
    fs_hat: np.ndarray
    link_measured: np.ndarray
    estimates: np.ndarray | None
    interleaved: bool


@dataclass
class _Setup:
    """What every sample needs: the schedule, the sensors, the law, the delays."""

    faults: FaultSchedule
    sensors: SensorSampler
    law: TrackingLaw
    column: int | None
    link: int
    actuator: bool
    limit: float | None
    y_delay: int
    u_delay: int


def _setup(scenario: Scenario, params: RobotParameters, t: np.ndarray) -> _Setup:
    cfg = scenario.control
    rng = np.random.default_rng(scenario.seed)
    faults = FaultSchedule.from_scenario(scenario, t)
    sensors = SensorSampler(scenario, faults, rng, STATE_NAMES)
    outputs = list(sensors.outputs)
    law = TrackingLaw(cfg, feedforward(cfg, params, t), outputs,
                      scenario.sampling.sample_time_s)
    fixed = cfg.corrected(scenario.sampling.sensor_fault_output)
    perturb = scenario.plant.perturb
    return _Setup(faults=faults, sensors=sensors, law=law,
                  column=outputs.index(fixed[0]) if fixed else None,
                  link=outputs.index("link_angle"), actuator=cfg.actuator,
                  limit=cfg.limit_v, y_delay=perturb.measurement_delay_samples,
                  u_delay=perturb.input_delay_samples)


def _delivered(rows: np.ndarray, k: int, delay: int, current: np.ndarray) -> np.ndarray:
    """``y_{k-d}`` (``current`` when ``d = 0``, NaN before the first delivery)."""
    if delay == 0:
        return current
    return rows[k - delay] if k >= delay else np.full(current.shape, np.nan)


def closed_loop(scenario: Scenario, plant: FlexibleJointPlant, params: RobotParameters,
                feedback: FaultFeedback) -> LoopTrace:
    """Steps 1-6 of every sample (module docstring) for ``scenario.control``.

    Parameters
    ----------
    scenario : Scenario
        With a ``[control]`` section.
    plant : FlexibleJointPlant
        Reset to the scenario's initial state first.
    params : RobotParameters
        The observer's nominal model: the feedforward (C2) is computed on it.
    feedback : FaultFeedback
        Reset first; consulted before every ``u_k``, told every ``(u_k, y_k)``.
    """
    T, N = scenario.sampling.sample_time_s, scenario.n_samples
    t = np.arange(N) * T
    s = _setup(scenario, params, t)
    ic = scenario.plant.initial
    plant.reset(ic.motor_angle, ic.link_angle, ic.motor_velocity, ic.link_velocity)
    s.law.reset()
    feedback.reset()
    z_true, qpos = np.empty((N, len(STATE_NAMES))), np.empty((N, plant.model.nq))
    y = np.empty((N, len(s.sensors.outputs)))
    u, f_true = np.empty((N, 1)), np.zeros((N, len(scenario.fault_names)))
    cols = {name: np.empty(N) for name in ("u_cmd", "fa_hat", "fs_hat", "link_measured")}
    steps = scenario.steps_per_sample
    sim0 = time.perf_counter()
    for k in range(N):
        preview, injected = s.sensors.sample(k, plant.descriptor_state())          # 1
        reading = _delivered(y, k, s.y_delay, preview)
        fa_hat, fs_hat = feedback.estimate(k, injected)                             # 2
        u_cmd = s.law.command(k, corrected(reading, s.column, fs_hat))              # 3
        u[k, 0] = accommodated(u_cmd, fa_hat if s.actuator else 0.0, s.limit)
        applied = u[k - s.u_delay, 0] if k >= s.u_delay else 0.0
        plant.set_input(applied, s.faults.actuator[k])                              # 4
        z_true[k], qpos[k] = plant.descriptor_state(), plant.qpos()
        y[k], f_true[k] = s.sensors.sample(k, z_true[k])
        feedback.observe(u[k, 0], _delivered(y, k, s.y_delay, y[k]))                # 5
        plant.advance(steps)                                                        # 6
        for name, value in zip(cols, (u_cmd, fa_hat, fs_hat, reading[s.link]), strict=True):
            cols[name][k] = value
    delivered = np.full_like(y, np.nan)
    delivered[s.y_delay:] = y[:N - s.y_delay]
    return LoopTrace(
        t=t, u=u, z_true=z_true, y=delivered, f_true=f_true, qpos=qpos, faults=s.faults,
        warnings=plant.check_warnings(), simulate_s=time.perf_counter() - sim0,
        noise_std=s.sensors.noise_std, quantisation=s.sensors.quantisation,
        reference=s.law.ref.r.copy(), estimates=getattr(feedback, "rows", None),
        interleaved=feedback.interleaved, **cols)
