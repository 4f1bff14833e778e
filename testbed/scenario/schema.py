"""The schema of a scenario file (``scenarios/*.toml``): pydantic models and their checks.

A bad field gives one line that names the file, the field and the problem
(:class:`ScenarioError`, a ``ValueError``; the message is formed by
:mod:`testbed.scenario.load`). The format is documented in the README ("Scenario format")
and in ``scenarios/paper.toml``.
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import Field, field_validator, model_validator

from observer.vocabulary import Discretisation, Method, Relaxation
from testbed.errors import BadInputError
from testbed.scenario.control import ControlBounds, ControlConfig, check_control
from testbed.scenario.detection import DetectionConfig, check_detection
from testbed.scenario.faults import FaultConfig, check_intermittent_pulses, episodes
from testbed.scenario.fields import NoneInToml, NonNegative, Positive, StateName, Strict
from testbed.scenario.paths import ROBOT_MJCF, SCENARIO_DIR
from testbed.scenario.plant_sections import (
    PERTURBABLE_PARAMETERS,
    InitialState,
    InputConfig,
    ModelConfig,
    PerturbConfig,
    PlantConfig,
    SamplingConfig,
    ScaleFactor,
    SensorConfig,
)

__all__ = [
    "MAX_PHYSICS_STEPS",
    "MAX_SAMPLES",
    "MAX_STEPS_PER_SAMPLE",
    "PERTURBABLE_PARAMETERS",
    "BoundsConfig",
    "DetectionConfig",
    "FaultConfig",
    "InitialState",
    "InputConfig",
    "KalmanGainsConfig",
    "ModelConfig",
    "ObserverConfig",
    "PerturbConfig",
    "PlantConfig",
    "SamplingConfig",
    "Scenario",
    "ScenarioError",
    "SensorConfig",
    "SeparationConfig",
]


#: Limits that keep a run within this machine's memory and a working day.
MAX_SAMPLES = 1_000_000
MAX_STEPS_PER_SAMPLE = 10_000
MAX_PHYSICS_STEPS = 50_000_000

class ScenarioError(BadInputError):
    """A scenario file is missing, unreadable or invalid; the message is one line."""


class SeparationConfig(Strict):
    """Method "separation": its weights (observer.lmi.separation.SeparationWeights,
    docs/method.md section 12); the noise channel's stds come from the sensors."""

    # Weight of each fault's change to the other fault's error: one, or [fa, fs].
    cross: NonNegative | list[NonNegative] = 1.0
    speed: NonNegative = 0.0       # weight of each fault's own (time-weighted) error
    rate: Annotated[float, Field(gt=0, le=1)] | None = None   # of the own channels; None: beta
    noise: NonNegative = 0.0       # weight of the sensor noise to the fault errors
    fault_scale: list[Positive] | None = None   # units of [fa, fs]; None: 0.3 V, 0.05 rad
    refine: Annotated[int, Field(ge=0, le=100)] = 8
    # Design on the mean-value region observer.region_rad too (where the model allows it).
    mean_value: bool = True


class KalmanGainsConfig(Strict):
    """Method "kalman_gains": per-rule DARE gains; the noise model is the filters' (their
    setting names, testbed.estimators.noise_rule.NoiseSettings), each None: the rule's."""

    # Prescribed degree of stability of each rule's Kalman predictor (None: the plain DARE).
    alpha: Annotated[float, Field(gt=0, le=1)] | None = None
    # Std of the unmodelled torque on the motor and on the link (N m), held over a sample.
    motor_torque_std: NonNegative | None = None
    link_torque_std: NonNegative | None = None
    # Per-sample std of the faults' random walks (V, rad); the rule: 1e-2, 1e-3.
    fa_walk_std: Positive | None = None
    fs_walk_std: Positive | None = None
    # Floor of every channel's measurement std (its SI unit); the rule: 1e-5.
    measurement_floor_std: Positive | None = None


class ObserverConfig(Strict):
    """Observer design: LMI method, decay rate, discretisation, premise, initial estimate."""

    method: Method = "decay"
    beta: Annotated[float, Field(gt=0, lt=1)] = 0.9
    # The region |thl|, |thl_hat| <= region_rad (rad) of the mean-value certificate: where
    # method "meanvalue" designs its gains, and where every run's gains are certified.
    region_rad: Annotated[float, Field(gt=0, le=math.pi)] = math.pi / 2
    # The region of the lipschitz certificate: |thl| <= link_angle_bound_rad (rad).
    link_angle_bound_rad: Positive = 0.02
    relaxation: Relaxation = "none"
    margin: Positive = 1e-4
    discretisation: Discretisation = "euler"
    premise: Literal["estimate", "measured"] = "estimate"
    initial_estimate: list[float] | None = None
    # Gains W_i (q, n1, p) from a file (key "gains", relative to the scenario) instead of
    # the synthesis: a user's own design run on the plant, certified like any other.
    gains: Annotated[str, Field(min_length=1)] | None = None
    # Method "robust": the box of plant parameters the gains must tolerate, as factors on
    # the nominal model's values, e.g. { spring_stiffness = [0.95, 1.05] } (the corners of
    # the box are the LMI's plant vertices; names as in [plant.perturb].scale).
    robust_scale: dict[Literal[PERTURBABLE_PARAMETERS], tuple[ScaleFactor, ScaleFactor]] = {}
    separation: SeparationConfig = SeparationConfig()
    kalman_gains: KalmanGainsConfig = KalmanGainsConfig()

    @model_validator(mode="after")
    def _robust_box(self):
        if self.method == "robust" and not self.robust_scale:
            raise ValueError("robust_scale: method 'robust' needs the parameter box, e.g. "
                             "{ spring_stiffness = [0.95, 1.05] }")
        for name, (low, high) in self.robust_scale.items():
            if low > high:
                raise ValueError(f"robust_scale.{name}: low {low} is above high {high}")
        return self


class BoundsConfig(ControlBounds):
    """Pass/fail bounds (``testbed.run.metrics``; the tracking ones: ``testbed.control``)."""

    # "none": no settle bound (a fault an estimate cannot settle on: a stuck sensor's
    # moving offset, a gain fault's -a u)
    settle_time_s: Annotated[Positive | None, NoneInToml] = 0.3
    band_rel: Positive = 0.05
    # A floor on the band in the fault's unit: one number for every fault, or one per
    # fault channel (fa in V, fs in rad), e.g. { fa = 0.01, fs = 0.001 }.
    band_abs: NonNegative | dict[Literal["fa", "fs"], NonNegative] = 0.0
    check_fault_ends: bool = True
    # The peak-error window after t = 0 and after each fault change (testbed.run.metrics).
    transient_s: NonNegative = 1.0
    # Steady samples (the error after settling, for every estimator alike): at least this
    # long after t = 0 and after every fault change at or before them.
    steady_after_s: NonNegative = 5.0
    fault_error: dict[str, Positive] = {}
    state_error: dict[StateName, Positive] = {}
    require_sector: bool = True
    # Fail the run unless its gains carry the mean-value certificate on observer.region_rad
    # and the plant and the estimate stayed inside that region after transient_s.
    require_certified_region: bool = False
    # Which estimator the bounds judge: the T-S observer (the testbed's subject) or one of
    # the scenario's baselines (by its name in the run); every estimator's metrics are in
    # the summary either way.
    judge: Annotated[str, Field(pattern=r"^[A-Za-z][A-Za-z0-9_]*$")] = "ts"

    def band_abs_for(self, fault: str) -> float:
        """The band's floor for fault ``fault`` (0 when a per-fault table omits it)."""
        if isinstance(self.band_abs, dict):
            return float(self.band_abs.get(fault, 0.0))
        return float(self.band_abs)

    @field_validator("fault_error")
    @classmethod
    def _fault_names(cls, v):
        for name in v:
            if name not in ("fa", "fs"):
                raise ValueError(f"unknown fault {name!r} (use 'fa' or 'fs')")
        return v


class Scenario(Strict):
    """A whole scenario file."""

    # The default output directory is runs/<name>: a plain name, no path.
    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_-]*$", max_length=100)]
    description: str = ""
    expect: Literal["pass", "fail"] = "pass"
    expect_reason: str = ""
    horizon_s: Positive = 80.0
    seed: Annotated[int, Field(ge=0, lt=2**63)] = 0
    plant: PlantConfig = PlantConfig()
    model: ModelConfig = ModelConfig()
    sampling: SamplingConfig = SamplingConfig()
    input: InputConfig = InputConfig()
    faults: list[FaultConfig] = []
    observer: ObserverConfig = ObserverConfig()
    # Estimators run beside the T-S observer on the same samples (testbed.estimators):
    # shipped names, "module:Class", "file.py:Class" (relative to this file) or an entry
    # point of group testbed.estimators; resolved when the run is built (an unknown or
    # unimportable one is bad input). Pass/fail stays the T-S observer's unless
    # bounds.judge names another.
    baselines: list[Annotated[str, Field(min_length=1)]] = []
    # Keyword settings per estimator, by its name in the run: [estimator_settings.ekf]
    # (checked against the estimator's settings when the run is built).
    estimator_settings: dict[str, dict[str, Any]] = {}
    bounds: BoundsConfig = BoundsConfig()
    control: ControlConfig | None = None  # link tracking with accommodation (docs/control.md)
    # Alarms from every estimator's fault estimate (docs/diagnosis.md); off when absent.
    detection: DetectionConfig | None = None
    path: str = ""

    @model_validator(mode="after")
    def _cross_checks(self):
        T = self.sampling.sample_time_s
        dt = self.plant.timestep_s
        ratio = T / dt
        if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
            raise ValueError(
                f"sampling.sample_time_s ({T}) must be a whole multiple of plant.timestep_s ({dt})"
            )
        if self.horizon_s < 10 * T:
            raise ValueError("horizon_s: shorter than ten samples")
        if self.horizon_s / T > MAX_SAMPLES:
            raise ValueError(f"horizon_s: {self.horizon_s / T:.3g} samples of {T} s; at most "
                             f"{MAX_SAMPLES} fit a run's memory")
        if round(ratio) > MAX_STEPS_PER_SAMPLE:
            raise ValueError(f"plant.timestep_s: {round(ratio)} physics steps per sample; at "
                             f"most {MAX_STEPS_PER_SAMPLE}")
        if self.horizon_s / dt > MAX_PHYSICS_STEPS:
            raise ValueError(f"plant.timestep_s: {self.horizon_s / dt:.3g} physics steps over "
                             f"horizon_s; at most {MAX_PHYSICS_STEPS:.0e} (about an hour)")
        for k, f in enumerate(self.faults):
            last_sample = (self.n_samples - 1) * T
            if f.start_s > last_sample + 1e-9:
                raise ValueError(f"faults[{k}].start_s ({f.start_s}) is after the last sample "
                                 f"({last_sample:g} s) of horizon_s")
            if f.channel == "sensor" and self.sampling.sensor_fault_output is None:
                raise ValueError(f"faults[{k}]: sensor fault but sampling.sensor_fault_output "
                                 "is not set")
        for ch in ("actuator", "sensor"):
            windows = sorted((f.start_s, f.end_s) for f in self.faults if f.channel == ch)
            for (a0, a1), (b0, _) in itertools.pairwise(windows):
                if b0 < a1:
                    raise ValueError(f"faults: two {ch} episodes overlap ({a0}-{a1} and {b0}-)")
        for name in self.bounds.fault_error:
            if name not in self.fault_names:
                raise ValueError(f"bounds.fault_error.{name}: this scenario has no fault {name!r} "
                                 "(sampling.sensor_fault_output is 'none')")
        if self.input.kind == "pd" and "motor_angle" not in self.sampling.outputs:
            raise ValueError("input.kind = 'pd' needs motor_angle among sampling.outputs")
        if len(set(self.baselines)) != len(self.baselines):
            raise ValueError("baselines: a baseline is named twice")
        # A "module:Class" spec's name is known once resolved (testbed.estimators.setup)
        if (self.bounds.judge != "ts" and self.bounds.judge not in self.baselines
                and not any(":" in b for b in self.baselines)):
            raise ValueError(f"bounds.judge: {self.bounds.judge!r} is not among baselines")
        self._steady_samples_exist()
        ie = self.observer.initial_estimate
        n1 = 4 + 1 + (self.sampling.sensor_fault_output is not None)
        if ie is not None and len(ie) != n1:
            raise ValueError(f"observer.initial_estimate: needs {n1} values "
                             "(z1..z4, fa, fs as configured)")
        if not all(math.isfinite(a) for a in self.input.amplitudes):
            raise ValueError("input.amplitudes must be finite")
        check_intermittent_pulses(self.faults, T)
        if self.detection is not None:
            check_detection(self.detection, self.faults, self.fault_names, self.baselines)
        return check_control(self)

    def _steady_samples_exist(self) -> None:
        """A bound on the error after settling needs a steady sample (testbed.run.metrics:
        ``steady_after_s`` after t = 0 and after every fault change before it)."""
        if not (self.bounds.fault_error or self.bounds.state_error):
            return
        t = np.arange(self.n_samples) * self.sampling.sample_time_s
        wait = self.bounds.steady_after_s
        steady = t >= t[0] + wait
        for e in {x for f in self.faults for ep in episodes(f) for x in ep}:  # pulses too
            steady &= ~((t >= e - 1e-12) & (t < e + wait))
        if not steady.any():
            raise ValueError(f"bounds.steady_after_s: {wait} s after t = 0 and after every "
                             "fault change leaves no steady sample, but bounds.fault_error "
                             "or bounds.state_error bounds the error after settling")

    # ---------------------------------------------------------------- helpers
    @property
    def steps_per_sample(self) -> int:
        """Physics steps between two observer samples."""
        return round(self.sampling.sample_time_s / self.plant.timestep_s)

    @property
    def n_samples(self) -> int:
        """Observer samples over the horizon."""
        return int(math.floor(self.horizon_s / self.sampling.sample_time_s + 1e-9))

    def _relative_to_file(self, path: str) -> Path:
        """A path from the scenario file, resolved (relative to its folder)."""
        base = Path(self.path).parent if self.path else SCENARIO_DIR
        return (base / path).resolve()

    def mjcf_path(self) -> Path:
        """The plant's MJCF file: ``plant.mjcf`` from the scenario file, or the robot."""
        if self.plant.mjcf is None:
            return ROBOT_MJCF.resolve()
        return self._relative_to_file(self.plant.mjcf)

    def gains_path(self) -> Path | None:
        """``observer.gains`` from the scenario file (None: the gains are synthesised)."""
        if self.observer.gains is None:
            return None
        return self._relative_to_file(self.observer.gains)

    def model_mjcf_path(self) -> Path:
        """The MJCF the observer's nominal model is derived from (default: the plant's)."""
        if self.model.mjcf is None:
            return self.mjcf_path()
        return self._relative_to_file(self.model.mjcf)

    @property
    def fault_names(self) -> tuple[str, ...]:
        """Fault channels the observer estimates, actuator first: ``("fa", "fs")``."""
        names = ["fa"]
        if self.sampling.sensor_fault_output is not None:
            names.append("fs")
        return tuple(names)
