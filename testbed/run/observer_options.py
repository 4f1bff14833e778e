"""The keyword arguments of :func:`observer.synthesize` that methods ``separation`` and
``kalman_gains`` take from a scenario (docs/method.md section 12).

Both use the baselines' noise rule (:mod:`testbed.estimators.noise_rule`): ``separation``
its measurement stds for the noise channel, ``kalman_gains`` its ``Q`` and ``R`` (with
``observer.kalman_gains.fault_walk_std`` in place of the rule's fault walks when given).
The fault units of ``separation`` default to :data:`FAULT_SCALE`, fixed for every scenario
and not read from the scenario's faults.
"""

from __future__ import annotations

import numpy as np

from observer.decomposition import AugmentedModel
from testbed.errors import BadInputError
from testbed.estimators.noise_rule import (
    RULE,
    NoiseSettings,
    RobotFilterSetup,
    _measurement_cov,
    _process_cov,
)
from testbed.robot.certificates import mean_value_vertices
from testbed.robot.parameters import RobotParameters
from testbed.scenario import Scenario

__all__ = ["FAULT_SCALE", "method_options"]

#: Units of ``[fa, fs]`` in the ``separation`` objective (V, rad): the paper scenario's steps.
FAULT_SCALE = {"fa": 0.3, "fs": 0.05}


def _setup(scenario: Scenario) -> RobotFilterSetup:
    """The noise rule's setup: sampling, outputs and each output's sensor imperfections."""
    s = scenario.sampling
    std = [s.sensors[o].noise_std if o in s.sensors else 0.0 for o in s.outputs]
    quant = [s.sensors[o].quantisation if o in s.sensors else 0.0 for o in s.outputs]
    return RobotFilterSetup(s.sample_time_s, tuple(s.outputs), s.sensor_fault_output,
                            np.asarray(std, float), np.asarray(quant, float))


def _faults(scenario: Scenario) -> list[str]:
    return ["fa"] + ([] if scenario.sampling.sensor_fault_output is None else ["fs"])


def separation_options(scenario: Scenario, aug: AugmentedModel) -> dict:
    """``options`` and ``vertices`` of method ``separation``."""
    cfg = scenario.observer.separation
    scale = cfg.fault_scale or [FAULT_SCALE[f] for f in _faults(scenario)]
    std = np.sqrt(np.diag(_measurement_cov(_setup(scenario))))
    options = {"cross": cfg.cross, "speed": cfg.speed, "rate": cfg.rate,
               "noise": cfg.noise, "fault_scale": tuple(scale),
               "noise_std": tuple(std), "refine": cfg.refine}
    vertices = None
    if cfg.mean_value:
        try:
            vertices = mean_value_vertices(aug, scenario.observer.region_rad)
        except BadInputError:  # e.g. ZOH rules: no mean-value structure, rules only
            vertices = None
    return {"options": options, "vertices": vertices}


def kalman_options(scenario: Scenario, params: RobotParameters) -> dict:
    """``options`` of method ``kalman_gains``: the noise rule's ``Q``, ``R`` and ``alpha``."""
    cfg = scenario.observer.kalman_gains
    setup = _setup(scenario)
    walks = cfg.fault_walk_std
    noise = NoiseSettings(fa_walk_std=walks.get("fa", RULE.fa_walk_std),
                          fs_walk_std=walks.get("fs", RULE.fs_walk_std))
    return {"options": {"process": _process_cov(params, setup, noise),
                        "measurement": _measurement_cov(setup), "alpha": cfg.alpha}}


def method_options(scenario: Scenario, aug: AugmentedModel, method: str,
                   params: RobotParameters | None) -> dict:
    """The extra keyword arguments of :func:`observer.synthesize` for ``method`` ({} for the
    methods that need none from here)."""
    if method == "separation":
        return separation_options(scenario, aug)
    if method == "kalman_gains":
        if params is None:
            params = RobotParameters.from_mjcf(scenario.model_mjcf_path())
        return kalman_options(scenario, params)
    return {}
