"""The estimators a ``[control]`` section feeds back, resolved before anything runs.

``control.accommodate`` and each of ``control.compare`` is ``"none"``, ``"true"`` or an
estimator spec, resolved by :func:`testbed.estimators.registry.resolve` (a shipped name,
``module:Class``, ``file.py:Class`` relative to the scenario file, an entry point). An
unknown or unimportable spec, a setting it refuses, or an in-loop T-S observer with the
measured premise (its weights would come from the run's own true state) is bad input:
exit 2, one line naming the scenario file and the field.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from testbed.estimators.base import EstimatorContext, EstimatorError
from testbed.estimators.registry import estimator_name, make, resolve
from testbed.scenario import Scenario
from testbed.scenario.control import ACCOMMODATE_NONE, ACCOMMODATE_TRUE

__all__ = ["FeedbackSpec", "feedback_specs"]


@dataclass(frozen=True)
class FeedbackSpec:
    """One estimator the closed loops feed back: its class and keyword settings."""

    spec: str
    cls: type
    settings: dict
    field: str


def _fields(scenario: Scenario) -> list[tuple[str, str]]:
    cfg = scenario.control
    return [("control.accommodate", cfg.accommodate)] + [
        (f"control.compare[{i}]", name) for i, name in enumerate(cfg.compare)]


def feedback_specs(scenario: Scenario, context: EstimatorContext) -> dict[str, FeedbackSpec]:
    """``spec -> FeedbackSpec`` for every estimator of ``scenario.control`` (none without).

    Each is built once with its settings (``[estimator_settings.<name>]``; the T-S
    observer's are ``[observer]`` and the run's gains) to check them.

    Raises
    ------
    EstimatorError
        Naming the scenario file and the field (``control.accommodate``,
        ``control.compare[i]``).
    """
    if scenario.control is None:
        return {}
    where = Path(scenario.path) if scenario.path else None
    out: dict[str, FeedbackSpec] = {}
    for field, spec in _fields(scenario):
        if spec in (ACCOMMODATE_NONE, ACCOMMODATE_TRUE):
            continue
        try:
            cls = resolve(spec, relative_to=where)
        except EstimatorError as exc:
            raise EstimatorError(f"{scenario.path}: {field}: {exc}") from None
        name = estimator_name(cls)
        if name == "ts":
            if scenario.observer.premise == "measured":
                raise EstimatorError(f"{scenario.path}: {field}: the T-S observer cannot "
                                     "feed back with observer.premise = 'measured' (its "
                                     "weights would come from the run's true state)")
            out[spec] = FeedbackSpec(spec, cls, {}, field)
            continue
        settings = dict(scenario.estimator_settings.get(name, {}))
        try:
            make(cls, context, settings, field=f"estimator_settings.{name}")
        except EstimatorError as exc:
            raise EstimatorError(f"{scenario.path}: {field}: {exc}") from None
        out[spec] = FeedbackSpec(spec, cls, settings, field)
    return out
