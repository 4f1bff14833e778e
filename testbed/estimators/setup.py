"""A scenario's estimators: their context, their specs resolved and their settings checked.

:func:`estimator_context` builds the :class:`~testbed.estimators.base.EstimatorContext`
a scenario gives every estimator (the observer's nominal model, the sampled channels, the
sensors' noise and quantisation, the initial estimate); :func:`scenario_estimators`
resolves the scenario's ``baselines`` and ``[estimator_settings.<name>]`` and builds each
estimator once, so that a bad spec or setting is bad input (exit 2, the file and field
named) before anything runs.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from observer.model import DescriptorTSModel
from testbed.estimators.base import EstimatorContext, EstimatorError
from testbed.estimators.registry import estimator_name, make, resolve
from testbed.robot.parameters import RobotParameters
from testbed.scenario import Scenario

__all__ = [
    "EstimatorSpec",
    "estimator_context",
    "scenario_estimators",
]

#: Names an estimator of a run may not take (their paths in the recording are others').
RESERVED_NAMES = ("state", "fault")


@dataclass(frozen=True)
class EstimatorSpec:
    """One baseline of a scenario, resolved: its name in the run, class and settings."""

    name: str
    spec: str
    cls: type
    settings: dict
    field: str


def estimator_context(scenario: Scenario, params: RobotParameters, model: DescriptorTSModel
                      ) -> EstimatorContext:
    """What every estimator of ``scenario`` is given (nominal model, channels, sensors)."""
    sampling = scenario.sampling
    outputs = tuple(sampling.outputs)
    noise = np.array([sampling.sensors[o].noise_std if o in sampling.sensors else 0.0
                      for o in outputs])
    quant = np.array([sampling.sensors[o].quantisation if o in sampling.sensors else 0.0
                      for o in outputs])
    n = 4 + len(scenario.fault_names)
    ie = scenario.observer.initial_estimate
    return EstimatorContext(
        sample_time=float(sampling.sample_time_s), params=params, model=model,
        outputs=outputs, sensor_fault_output=sampling.sensor_fault_output,
        fault_names=tuple(scenario.fault_names), noise_std=noise, quantisation=quant,
        initial_estimate=np.zeros(n) if ie is None else np.asarray(ie, dtype=float),
        discretisation=scenario.observer.discretisation,
        sector_rad=scenario.model.sector_rad)


def _fail(scenario: Scenario, exc: EstimatorError, field: str) -> EstimatorError:
    msg = str(exc)
    return EstimatorError(f"{scenario.path}: {msg}" if msg.startswith(field)
                          else f"{scenario.path}: {field}: {msg}")


def _resolve_all(scenario: Scenario) -> list[EstimatorSpec]:
    specs, where = [], Path(scenario.path) if scenario.path else None
    for k, spec in enumerate(scenario.baselines):
        field = f"baselines[{k}]"
        try:
            cls = resolve(spec, relative_to=where)
        except EstimatorError as exc:
            raise _fail(scenario, exc, field) from None
        name = estimator_name(cls)
        if name == "ts" or name in RESERVED_NAMES:
            raise EstimatorError(f"{scenario.path}: {field}: {spec!r} is named {name!r}, "
                                 "reserved (the T-S observer or a recording path)")
        if name in (s.name for s in specs):
            raise EstimatorError(f"{scenario.path}: {field}: a second estimator named "
                                 f"{name!r}")
        settings = dict(scenario.estimator_settings.get(name, {}))
        specs.append(EstimatorSpec(name, spec, cls, settings, f"estimator_settings.{name}"))
    return specs


def scenario_estimators(scenario: Scenario, context: EstimatorContext) -> list[EstimatorSpec]:
    """The scenario's baselines, resolved, each built once with its settings.

    Raises
    ------
    EstimatorError
        ``baselines[k]``: unknown, not importable, not an estimator class, or a name
        taken twice; ``estimator_settings.<name>``: not among the baselines, an unknown
        setting, one the estimator refuses, or a constructor that raises; ``bounds.judge``:
        not among the
        estimators (every message names the scenario file and the field).
    """
    specs = _resolve_all(scenario)
    names = [s.name for s in specs]
    for name in scenario.estimator_settings:
        if name not in names:
            why = (" (the T-S observer's settings are [observer])" if name == "ts" else "")
            raise EstimatorError(f"{scenario.path}: estimator_settings.{name}: not among "
                                 f"the baselines {names}{why}")
    judge = scenario.bounds.judge
    if judge != "ts" and judge not in names:
        raise EstimatorError(f"{scenario.path}: bounds.judge: {judge!r} is not among "
                             f"baselines {names}")
    for s in specs:
        try:
            make(s.cls, context, s.settings, field=s.field)
        except EstimatorError as exc:
            raise _fail(scenario, exc, s.field) from None
        except Exception as exc:  # a user's constructor: it cannot be built from this file
            where = f"baselines[{scenario.baselines.index(s.spec)}]"
            raise EstimatorError(f"{scenario.path}: {where}: {s.name} cannot be built: "
                                 f"{type(exc).__name__}: {exc}") from None
    return specs
