"""Scenario files (``scenarios/*.toml``): the schema, the shipped data paths and the loader.

:mod:`~testbed.scenario.schema` holds the pydantic models, :mod:`~testbed.scenario.load`
the one loader (:func:`load_scenario`), :mod:`~testbed.scenario.paths` where the shipped
``scenarios/`` and ``mjcf/`` lie. The public names are re-exported here.
"""

from testbed.scenario.load import (
    detection_thresholds,
    list_scenarios,
    load_scenario,
    read_scenario_data,
    resolve_scenario_path,
    scenario_from_data,
)
from testbed.scenario.paths import DEFAULT_SCENARIO, REPO_ROOT, ROBOT_MJCF, SCENARIO_DIR
from testbed.scenario.schema import (
    PERTURBABLE_PARAMETERS,
    BoundsConfig,
    DetectionConfig,
    FaultConfig,
    InputConfig,
    PerturbConfig,
    Scenario,
    ScenarioError,
)

__all__ = [
    "DEFAULT_SCENARIO",
    "PERTURBABLE_PARAMETERS",
    "REPO_ROOT",
    "ROBOT_MJCF",
    "SCENARIO_DIR",
    "BoundsConfig",
    "DetectionConfig",
    "FaultConfig",
    "InputConfig",
    "PerturbConfig",
    "Scenario",
    "ScenarioError",
    "detection_thresholds",
    "list_scenarios",
    "load_scenario",
    "read_scenario_data",
    "resolve_scenario_path",
    "scenario_from_data",
]
