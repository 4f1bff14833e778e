"""The plant-side sections of a scenario file: plant, model, sampling, input, faults.

Part of the schema (:mod:`testbed.scenario.schema` holds the observer, the bounds and the
whole :class:`~testbed.scenario.schema.Scenario`); the same one-line errors.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from testbed.robot.names import SCALED_FIELD
from testbed.scenario.fields import NoneInToml, NonNegative, Positive, StateName, Strict

__all__ = [
    "PERTURBABLE_PARAMETERS",
    "InitialState",
    "InputConfig",
    "ModelConfig",
    "PerturbConfig",
    "PlantConfig",
    "SamplingConfig",
    "ScaleFactor",
    "SensorConfig",
]


class InitialState(Strict):
    """Initial plant state (rad, rad/s)."""

    motor_angle: float = 0.0
    link_angle: float = 0.0
    motor_velocity: float = 0.0
    link_velocity: float = 0.0


#: Physical parameters of the robot that ``[plant.perturb].scale`` may scale (see
#: ``testbed.plant.perturb``); each factor changes that parameter alone, the others held.
PERTURBABLE_PARAMETERS = tuple(SCALED_FIELD)
ScaleFactor = Annotated[float, Field(gt=0, le=10)]


class PerturbConfig(Strict):
    """Changes applied to the plant's compiled MuJoCo model only, never to the observer's.

    ``scale`` multiplies named physical parameters (:data:`PERTURBABLE_PARAMETERS`); the
    other fields add effects the T-S model does not have: Coulomb friction
    (``frictionloss``, N m) and viscous damping (N m s/rad) on either joint, actuator
    saturation (``|u + fa| <= ctrl_limit_v``), and delays of whole samples on the
    measurements and on the input.
    """

    scale: dict[Literal[PERTURBABLE_PARAMETERS], ScaleFactor] = {}
    motor_frictionloss_nm: NonNegative = 0.0
    link_frictionloss_nm: NonNegative = 0.0
    motor_extra_damping_nms: NonNegative = 0.0
    link_damping_nms: NonNegative = 0.0
    ctrl_limit_v: Positive | None = None
    measurement_delay_samples: Annotated[int, Field(ge=0, le=100)] = 0
    input_delay_samples: Annotated[int, Field(ge=0, le=100)] = 0

    @property
    def is_nominal(self) -> bool:
        """No change at all: the plant is the observer's model."""
        return self == PerturbConfig()


class PlantConfig(Strict):
    """The MuJoCo plant: MJCF path, integrator, step.

    ``mjcf`` is relative to the scenario file; left out, it is the robot shipped with the
    testbed (:data:`ROBOT_MJCF`), wherever the scenario file lies.
    """

    mjcf: str | None = None
    integrator: Literal["RK4", "Euler", "implicit", "implicitfast"] = "RK4"
    timestep_s: Positive = 0.001
    initial: InitialState = InitialState()
    perturb: PerturbConfig = PerturbConfig()


class ModelConfig(Strict):
    """Where the observer's nominal model comes from: an MJCF (default: the plant's file),
    and the sector its two T-S rules describe.

    The path is relative to the scenario file. Only this model must be of the form the
    T-S builder assumes; the plant may hold friction, link damping and the like.
    ``sector_rad = R`` (``0 < R <= pi``, default ``pi``): the rules are the sector values
    ``rho = sin(R)/R`` and ``rho = 1`` of ``sin(thl) = rho thl``, exact on ``|thl| <= R``
    only; the run's sector check is then ``|thl| <= R`` (docs/method.md section 8).
    """

    mjcf: str | None = None
    sector_rad: float = math.pi

    @field_validator("sector_rad")
    @classmethod
    def _in_half_turn(cls, v: float) -> float:
        if not 0.0 < v <= math.pi:
            raise ValueError(f"must lie in (0, pi] (the sector |thl| <= R of the T-S rules), "
                             f"got {v!r}")
        return v

    @property
    def narrow_sector_rad(self) -> float | None:
        """``sector_rad`` when narrower than ``pi``, else None (the summary's key)."""
        return None if self.sector_rad == math.pi else self.sector_rad

    @property
    def sector_text(self) -> str:
        """The sector's bound as text: ``"pi"`` or ``"0.3 rad"``."""
        return "pi" if self.narrow_sector_rad is None else f"{self.sector_rad:g} rad"


class SensorConfig(Strict):
    """Measurement imperfections of one output channel."""

    noise_std: NonNegative = 0.0
    quantisation: NonNegative = 0.0


class SamplingConfig(Strict):
    """Which outputs the observer sees, every ``sample_time_s``, and which carries fs."""

    sample_time_s: Positive = 0.012
    outputs: list[StateName] = ["motor_angle", "link_angle", "motor_velocity"]
    # "none": no sensor-fault channel
    sensor_fault_output: Annotated[StateName | None, NoneInToml] = "link_angle"
    drop_probability: Annotated[float, Field(ge=0, lt=1)] = 0.0
    sensors: dict[StateName, SensorConfig] = {}

    @field_validator("outputs")
    @classmethod
    def _unique(cls, v):
        if not v:
            raise ValueError("at least one output is needed")
        if len(set(v)) != len(v):
            raise ValueError("outputs must not repeat")
        return v

    @model_validator(mode="after")
    def _fault_output_measured(self):
        if self.sensor_fault_output is not None and self.sensor_fault_output not in self.outputs:
            raise ValueError(
                f"sensor_fault_output {self.sensor_fault_output!r} is not among outputs"
            )
        for name in self.sensors:
            if name not in self.outputs:
                raise ValueError(f"sensors.{name}: not among outputs")
        return self


class InputConfig(Strict):
    """The input u (volts).

    ``kind``: ``"sines"`` (sum of ``amplitudes[i] sin(frequencies_rad_s[i] t + phases[i])``
    plus ``offset``), ``"steps"`` (value ``values[i]`` from ``times_s[i]``), ``"chirp"``
    (``amplitude sin(phase(t))``, frequency sweeping linearly from ``f0_hz`` to ``f1_hz``
    over the horizon), ``"pd"`` (``kp (r - thm_measured) - kd wm_measured`` with the
    reference ``r`` a sum of sines given by ``amplitudes``/``frequencies_rad_s``).
    """

    kind: Literal["sines", "steps", "chirp", "pd"] = "sines"
    amplitudes: list[float] = [0.5, 0.2]
    frequencies_rad_s: list[NonNegative] = [0.5, 1.3]
    phases: list[float] | None = None
    offset: float = 0.0
    times_s: list[NonNegative] = []
    values: list[float] = []
    amplitude: float = 0.5
    f0_hz: NonNegative = 0.05
    f1_hz: NonNegative = 1.0
    kp: float = 2.0
    kd: float = 0.2
    limit_v: Positive | None = None

    @model_validator(mode="after")
    def _consistent(self):
        if self.kind in ("sines", "pd"):
            if len(self.amplitudes) != len(self.frequencies_rad_s):
                raise ValueError("amplitudes and frequencies_rad_s must have the same length")
            if self.phases is not None and len(self.phases) != len(self.amplitudes):
                raise ValueError("phases must have the same length as amplitudes")
        if self.kind == "steps":
            if not self.times_s or len(self.times_s) != len(self.values):
                raise ValueError("steps need times_s and values of the same, non-zero length")
            if any(b <= a for a, b in zip(self.times_s, self.times_s[1:], strict=False)):
                raise ValueError("times_s must increase")
        return self
