"""The ``[control]`` section of a scenario: link tracking with fault accommodation.

:class:`ControlConfig` is the controller (the link-angle reference ``r(t)``, the nominal
feedforward, the motor and link PD gains, the actuator's limit) and what feeds back into
it (``accommodate``: no estimate, the injected faults, or an estimator's estimates; which
faults are accommodated: the actuator fault, the sensor-fault channel). :class:`ControlBounds`
holds the ``[bounds]`` fields that judge the tracking. The laws are in
docs/control.md; :func:`check_control` is the cross-field check the scenario calls.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field, field_validator, model_validator

from testbed.scenario.fields import NonNegative, Positive, StateName, Strict

#: A :class:`testbed.scenario.schema.Scenario` (not imported: schema imports this module).
Scenario = Any

__all__ = [
    "ACCOMMODATE_NONE",
    "ACCOMMODATE_TRUE",
    "ControlBounds",
    "ControlConfig",
    "check_control",
]

#: ``accommodate`` values that name no estimator: nothing feeds back, or the injected faults.
ACCOMMODATE_NONE, ACCOMMODATE_TRUE = "none", "true"

#: A controller gain: zero switches the term off, a negative gain is refused.
Gain = Annotated[float, Field(ge=0)]


def _check_source(value: str) -> str:
    """An ``accommodate`` value: ``none``, ``true`` or an estimator spec (not empty).

    The spec (a shipped name, ``module:Class``, ``file.py:Class``, an entry point) is
    resolved when the run is built (:mod:`testbed.control.specs`): an unknown one is
    refused there, before anything runs.
    """
    if not value.strip():
        raise ValueError("an estimator spec must not be empty (or 'none', 'true')")
    return value


class ControlConfig(Strict):
    """Link tracking ``thl -> r(t)`` by feedforward and PD feedback, with accommodation.

    ``u_cmd = u_ff + motor_kp (thm* - thm~) + motor_kd (wm* - wm~) + link_kp (r - thl~)
    + link_kd (r' - wl~)`` on the readings ``~`` (corrected by ``fs_hat`` on the
    sensor-fault channel), and the motor receives ``u = sat(u_cmd - fa_hat)``
    (docs/control.md, eqs. C1-C5).
    """

    #: Reference of the link angle (rad): ``offset_rad + sum a_i sin(w_i t + phi_i)``.
    amplitudes_rad: list[float] = [0.3]
    frequencies_rad_s: list[NonNegative] = [0.5]
    phases_rad: list[float] | None = None
    offset_rad: float = 0.0
    #: The nominal model's inverse along ``r`` (the link angle is a flat output).
    feedforward: bool = True
    motor_kp: Gain = 10.0
    motor_kd: Gain = 0.1
    link_kp: Gain = 8.0
    link_kd: Gain = 2.0
    #: The actuator's limit: ``u_cmd`` and ``u`` are clipped to ``[-limit_v, limit_v]``.
    limit_v: Positive | None = None
    #: What feeds back: "none", "true" (the injected faults) or an estimator.
    accommodate: str = ACCOMMODATE_NONE
    #: Subtract ``fa_hat`` from the motor's input.
    actuator: bool = True
    #: Channels read as ``y - fs_hat``; default: the sensor-fault channel, if any.
    correct: list[StateName] | None = None
    #: Other ``accommodate`` values run on the same scenario for comparison.
    compare: list[str] = []

    @field_validator("accommodate")
    @classmethod
    def _accommodate(cls, v: str) -> str:
        return _check_source(v)

    @field_validator("compare")
    @classmethod
    def _compare(cls, v: list[str]) -> list[str]:
        if len(set(v)) != len(v):
            raise ValueError("a run is named twice")
        return [_check_source(name) for name in v]

    @model_validator(mode="after")
    def _reference(self):
        if len(self.amplitudes_rad) != len(self.frequencies_rad_s):
            raise ValueError("amplitudes_rad and frequencies_rad_s must have the same length")
        if self.phases_rad is not None and len(self.phases_rad) != len(self.amplitudes_rad):
            raise ValueError("phases_rad must have the same length as amplitudes_rad")
        if self.accommodate in self.compare:
            raise ValueError(f"compare: {self.accommodate!r} is the accommodated run itself")
        return self

    def corrected(self, sensor_fault_output: str | None) -> tuple[str, ...]:
        """The channels read as ``y - fs_hat`` (``correct``, or the sensor-fault channel)."""
        if self.correct is not None:
            return tuple(self.correct)
        return () if sensor_fault_output is None else (sensor_fault_output,)

    @property
    def runs(self) -> tuple[str, ...]:
        """Every closed loop this section asks for: the accommodated one, then ``compare``."""
        return (self.accommodate, *self.compare)


class ControlBounds(Strict):
    """The ``[bounds]`` fields on the tracking of the accommodated run (need ``[control]``).

    ``tracking_rmse_ratio`` maps a compared run (e.g. ``none``, ``true``) to the largest
    allowed ratio of the accommodated run's tracking RMSE to that run's, in every fault
    window.
    """

    tracking_rmse_rad: Positive | None = None
    tracking_max_abs_rad: Positive | None = None
    window_tracking_rmse_rad: Positive | None = None
    effort_max_abs_v: Positive | None = None
    tracking_rmse_ratio: dict[str, Positive] = {}

    @property
    def control_bounded(self) -> bool:
        """Any control bound is set."""
        return any(getattr(self, f) for f in ControlBounds.model_fields)


def _check_bounds(scenario: Scenario) -> None:
    """Control bounds need ``[control]``; a ratio names a compared run."""
    bounds, control = scenario.bounds, scenario.control
    if control is None:
        if bounds.control_bounded:
            name = next(f for f in ControlBounds.model_fields if getattr(bounds, f))
            raise ValueError(f"bounds.{name}: needs a [control] section")
        return
    if (bounds.window_tracking_rmse_rad or bounds.tracking_rmse_ratio) and not scenario.faults:
        field = "window_tracking_rmse_rad" if bounds.window_tracking_rmse_rad else \
            "tracking_rmse_ratio"
        raise ValueError(f"bounds.{field}: the scenario has no fault window")
    for name in bounds.tracking_rmse_ratio:
        if name not in control.compare:
            raise ValueError(f"bounds.tracking_rmse_ratio.{name}: {name!r} is not among "
                             f"control.compare {control.compare}")


def check_control(scenario: Scenario) -> Scenario:
    """The cross-field checks of ``[control]``; returns ``scenario``.

    The corrected channels carry the sensor fault; the controller's readings are outputs;
    ``[input]`` is not given (the controller computes the input).

    Raises
    ------
    ValueError
        Naming the field (the loader adds the file).
    """
    _check_bounds(scenario)
    control = scenario.control
    if control is None:
        return scenario
    if "input" in scenario.model_fields_set:
        raise ValueError("input: a scenario with [control] gets its input from the "
                         "controller; remove [input]")
    sampling = scenario.sampling
    for name in control.correct or ():
        if name != sampling.sensor_fault_output:
            raise ValueError(f"control.correct: {name!r} carries no sensor fault "
                             f"(sampling.sensor_fault_output is "
                             f"{sampling.sensor_fault_output or 'none'!r})")
    needed = {"link_angle": True, "motor_angle": control.motor_kp > 0,
              "motor_velocity": control.motor_kd > 0}
    for output, used in needed.items():
        if used and output not in sampling.outputs:
            raise ValueError(f"control: the controller reads {output}; add it to "
                             "sampling.outputs")
    return scenario
