"""What a run is built from: the plant, the observer's nominal model, its design and certificate.

:func:`build` the MuJoCo plant and the observer's model from the scenario's MJCF,
:func:`design_observer` (the LMI synthesis the scenario asks for), :func:`certify_design`
(the robot's certificate of that design) and :func:`paper_theorem_check`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from observer import SynthesisResult, augmented_model
from observer.cache import cached_certified_decay, cached_synthesize
from observer.certify import Certificate
from observer.decomposition import AugmentedModel
from observer.model import DescriptorTSModel
from testbed.errors import BadInputError, PlantModelError
from testbed.estimators.base import EstimatorContext
from testbed.estimators.noise_rule import RobotFilterSetup
from testbed.estimators.setup import EstimatorSpec, estimator_context, scenario_estimators
from testbed.estimators.ts import design_gains, given_gains, load_gains, narrow_sector_check
from testbed.estimators.ts_options import synthesis_options
from testbed.plant.mujoco_plant import FlexibleJointPlant
from testbed.robot.certificates import (
    mean_value_vertices,
    parameter_box_plant,
)
from testbed.robot.parameters import SCALED_FIELD, RobotParameters
from testbed.robot.ts_model import robot_ts_model
from testbed.run.simulate import open_plant
from testbed.scenario import Scenario, detection_thresholds

if TYPE_CHECKING:  # imported by a scenario with [control] only (build)
    from testbed.control.specs import FeedbackSpec

__all__ = [
    "Built",
    "build",
    "certify_design",
    "design_observer",
    "method_options",
    "model_options",
    "paper_theorem_check",
    "sampling_setup",
]


@dataclass
class Built:
    """What a run is built from: the MuJoCo plant and the observer's nominal model.

    Attributes
    ----------
    plant : FlexibleJointPlant
        The "true" plant, simulated by MuJoCo (:func:`~testbed.run.simulate.open_plant`).
    params : RobotParameters
        The physical parameters the observer's model was derived from.
    model : DescriptorTSModel
        The observer's T-S descriptor model (eq. 1), from the compiled MJCF.
    context : EstimatorContext
        What every estimator of the run is given (the nominal model, the sensors).
    estimators : list of EstimatorSpec
        The scenario's baselines, resolved, their settings checked.
    feedback : dict of str to FeedbackSpec
        The estimators ``[control]`` feeds back (testbed.control.specs), resolved.
    """

    plant: FlexibleJointPlant
    params: RobotParameters
    model: DescriptorTSModel
    context: EstimatorContext | None = None
    estimators: list[EstimatorSpec] = field(default_factory=list)
    feedback: dict[str, FeedbackSpec] = field(default_factory=dict)


def build(scenario: Scenario, plant: FlexibleJointPlant | None = None) -> Built:
    """The plant and the observer's T-S model, each from its own compiled MJCF.

    The plant is ``[plant].mjcf`` with ``[plant.perturb]`` applied; the observer's nominal
    model is derived from ``[model].mjcf`` (default: the plant's file, compiled afresh and
    never perturbed), which must be of the form the T-S model assumes.

    Raises
    ------
    PlantModelError
        An MJCF cannot be compiled, or the model's is not of the assumed form (one line
        naming the scenario file, the field and the MJCF).
    BadInputError
        A perturbation the plant refuses; a method the sector ``model.sector_rad`` does
        not support; a baseline that cannot be resolved or one of
        its settings (:func:`testbed.estimators.setup.scenario_estimators`); an estimator
        ``[detection]`` has no threshold for; an estimator ``[control]`` feeds back that
        cannot be (:func:`testbed.control.specs.feedback_specs`).
    """
    plant = open_plant(scenario) if plant is None else plant
    field = "plant.mjcf" if scenario.model.mjcf is None else "model.mjcf"
    try:
        params = RobotParameters.from_mjcf(scenario.model_mjcf_path())
    except PlantModelError as exc:
        raise PlantModelError(f"{scenario.path}: {field}: {exc}") from None
    model = robot_ts_model(params, **model_options(scenario))
    _sector_check(scenario, scenario.observer.method)  # bad input before anything runs
    if scenario.gains_path() is not None:  # checked now: bad input before anything runs
        _given_gains(scenario, augmented_model(model))
    context = estimator_context(scenario, params, model)
    estimators = scenario_estimators(scenario, context)
    if scenario.detection is not None:  # every estimator of the run has its thresholds
        detection_thresholds(scenario, ["ts", *(s.name for s in estimators)])
    feedback = {}
    if scenario.control is not None:  # testbed.control: imported for a closed loop only
        from testbed.control.specs import feedback_specs

        feedback = feedback_specs(scenario, context)
    return Built(plant=plant, params=params, model=model, context=context,
                 estimators=estimators, feedback=feedback)


def model_options(scenario: Scenario) -> dict:
    """The keyword arguments of :func:`robot_ts_model` a scenario asks for (besides the
    parameters): sample time, outputs, fault channels, discretisation, sector."""
    return {"sample_time": scenario.sampling.sample_time_s,
            "outputs": tuple(scenario.sampling.outputs),
            "sensor_fault_output": scenario.sampling.sensor_fault_output,
            "actuator_fault": True,
            "discretisation": scenario.observer.discretisation,
            "sector_rad": scenario.model.sector_rad}


def design_observer(scenario: Scenario, model: DescriptorTSModel, *, method: str | None = None,
                    beta: float | None = None, aug=None,
                    params: RobotParameters | None = None) -> SynthesisResult:
    """Synthesise the gains for the scenario's observer settings (or overrides).

    ``params``: the nominal parameters ``model`` was built from (:attr:`Built.params`),
    needed by method ``robust`` only; read from ``[model].mjcf`` when not given.  With
    ``observer.gains`` the file's gains are the design (method ``"given"``; ``method`` and
    ``beta`` overrides do not apply).
    """
    obs = scenario.observer
    aug = augmented_model(model) if aug is None else aug
    if scenario.gains_path() is not None:
        return _given_gains(scenario, aug)
    method = method or obs.method
    plant = None
    if method in ("robust", "kalman_gains") and params is None:
        params = RobotParameters.from_mjcf(scenario.model_mjcf_path())
    if method == "robust":
        plant = _robust_plant(scenario, params)
    _sector_check(scenario, method)
    try:
        return design_gains(aug, method=method, beta=obs.beta if beta is None else beta,
                            margin=obs.margin, relaxation=obs.relaxation,
                            region_rad=obs.region_rad,
                            link_angle_bound_rad=obs.link_angle_bound_rad, plant=plant,
                            extra=method_options(scenario, aug, method, params))
    except BadInputError as exc:
        raise BadInputError(f"{scenario.path}: observer.method: {exc}") from None


def _sector_check(scenario: Scenario, method: str) -> None:
    """:func:`~testbed.estimators.ts.narrow_sector_check`, the scenario file named."""
    try:
        narrow_sector_check(method, scenario.model.sector_rad,
                            mean_value=scenario.observer.separation.mean_value)
    except BadInputError as exc:
        raise BadInputError(f"{scenario.path}: {exc}") from None


def method_options(scenario: Scenario, aug: AugmentedModel, method: str,
                   params: RobotParameters | None) -> dict:
    """The extra keyword arguments of :func:`observer.synthesize` that ``method`` takes
    from the scenario's ``[observer]`` (:func:`testbed.estimators.ts_options.synthesis_options`)."""
    obs = scenario.observer
    return synthesis_options(method, aug, sampling_setup(scenario), params,
                             separation=obs.separation, kalman_gains=obs.kalman_gains,
                             region_rad=obs.region_rad)


def sampling_setup(scenario: Scenario) -> RobotFilterSetup:
    """The noise rule's setup of a scenario: sampling, outputs and each output's sensor
    imperfections."""
    s = scenario.sampling
    std = [s.sensors[o].noise_std if o in s.sensors else 0.0 for o in s.outputs]
    quant = [s.sensors[o].quantisation if o in s.sensors else 0.0 for o in s.outputs]
    return RobotFilterSetup(s.sample_time_s, tuple(s.outputs), s.sensor_fault_output,
                            np.asarray(std, float), np.asarray(quant, float))


def _given_gains(scenario: Scenario, aug: AugmentedModel) -> SynthesisResult:
    """``observer.gains``: the file's gains as the run's design (exit 2 naming the file,
    the scenario and the key when they do not fit the model)."""
    path, obs = scenario.gains_path(), scenario.observer
    try:
        gains = load_gains(path, aug)
    except BadInputError as exc:
        raise BadInputError(f"{scenario.path}: observer.gains: {exc}") from None
    return given_gains(aug, gains, source=obs.gains, beta=obs.beta, margin=obs.margin,
                       relaxation=obs.relaxation)


def _robust_plant(scenario: Scenario, params: RobotParameters) -> dict[str, np.ndarray]:
    """The plant vertices of ``observer.robust_scale`` around the nominal parameters."""
    ranges = {SCALED_FIELD[k]: v for k, v in scenario.observer.robust_scale.items()}
    return parameter_box_plant(params, ranges, **model_options(scenario))


def certify_design(scenario: Scenario, aug: AugmentedModel, synthesis: SynthesisResult
                   ) -> Certificate | None:
    """The best decay the gains are proven to have on ``observer.region_rad`` with the
    premise from the estimate (mean-value certificate, :mod:`testbed.robot.certificates`).

    None when the model is not of the structure the certificate needs (e.g. ZOH rules, which
    are not affine in ``sin thl``, or a narrow ``model.sector_rad``, whose rules are not
    ``rho = 0, 1``) or there are no gains. It depends on the gains only, so
    a sweep computes it once per synthesis, like the gains. Both go through the on-disk
    cache (:mod:`observer.cache`), shared by every process and worker.
    """
    if not synthesis.feasible or scenario.model.sector_rad != math.pi:  # rules rho = 0, 1 only
        return None
    try:
        vertices = mean_value_vertices(aug, scenario.observer.region_rad)
    except BadInputError:
        return None
    return cached_certified_decay(aug, synthesis.gains, vertices,
                                  region=scenario.observer.region_rad,
                                  margin=scenario.observer.margin)


def paper_theorem_check(scenario: Scenario, model: DescriptorTSModel, aug=None
                        ) -> SynthesisResult:
    """The paper's Theorem (31) at its stated ``beta = 0.5`` (infeasible: the reasons).

    It does not depend on the run, so it is asked once by the caller (``testbed run``, the
    report), not by every run of a sweep.
    """
    aug = augmented_model(model) if aug is None else aug
    return cached_synthesize(aug, method="paper", beta=0.5, margin=scenario.observer.margin)
