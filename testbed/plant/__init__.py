"""The simulated plant: MuJoCo, its perturbations, and the signals a scenario feeds it.

:mod:`~testbed.plant.mujoco_plant` (the flexible joint robot in MuJoCo),
:mod:`~testbed.plant.perturb` (what makes the plant differ from the observer's model) and
:mod:`~testbed.plant.signals` (input, faults, the sensors' sampling) and
:mod:`~testbed.plant.trace` (what a simulation produces, :class:`PlantTrace`). The public
names are re-exported here.
"""

from testbed.plant.mujoco_plant import DEFAULT_MJCF, INTEGRATORS, FlexibleJointPlant
from testbed.plant.perturb import apply_perturbation, plant_parameters, relative_mismatch
from testbed.plant.signals import (
    FaultChannel,
    FaultSchedule,
    FaultWindow,
    InputSignal,
    SensorSampler,
)
from testbed.plant.trace import PlantTrace

__all__ = [
    "DEFAULT_MJCF",
    "INTEGRATORS",
    "FaultChannel",
    "FaultSchedule",
    "FaultWindow",
    "FlexibleJointPlant",
    "InputSignal",
    "PlantTrace",
    "SensorSampler",
    "apply_perturbation",
    "plant_parameters",
    "relative_mismatch",
]
