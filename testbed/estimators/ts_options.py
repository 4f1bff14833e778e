"""The keyword arguments of :func:`observer.synthesize` that methods ``separation`` and
``kalman_gains`` need on the robot (docs/method.md section 12).

Both use the baselines' noise model (:mod:`testbed.estimators.noise_rule`): ``separation``
the rule's measurement stds for the noise channel, ``kalman_gains`` the filters' ``Q`` and
``R`` of the noise settings of its table (``[observer.kalman_gains]``: the filters'
setting names, each one left out the rule's).  The fault units of ``separation`` default
to :data:`FAULT_SCALE`, fixed for every scenario and not read from the scenario's faults.
The scenario's ``[observer]`` reaches here through
:func:`testbed.run.build.method_options`; the estimator ``ts`` designing its own gains
passes its settings (:class:`testbed.estimators.ts.TSObserver`).
"""

from __future__ import annotations

import dataclasses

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
from testbed.scenario.schema import KalmanGainsConfig, SeparationConfig

__all__ = ["FAULT_SCALE", "KALMAN_NOISE_KEYS", "kalman_noise", "kalman_options",
           "separation_options", "synthesis_options"]

#: Units of ``[fa, fs]`` in the ``separation`` objective (V, rad): the paper scenario's steps.
FAULT_SCALE = {"fa": 0.3, "fs": 0.05}
#: The noise settings ``[observer.kalman_gains]`` may set (the filters' names).
KALMAN_NOISE_KEYS = ("motor_torque_std", "link_torque_std", "fa_walk_std", "fs_walk_std",
                     "measurement_floor_std")


def separation_options(cfg: SeparationConfig, setup: RobotFilterSetup, aug: AugmentedModel,
                       region_rad: float) -> dict:
    """``options`` and ``vertices`` of method ``separation`` (its weights ``cfg``; the
    mean-value vertices on ``region_rad`` where the model has them)."""
    faults = ["fa", "fs"][:setup.n_faults]
    scale = cfg.fault_scale or [FAULT_SCALE[f] for f in faults]
    std = np.sqrt(np.diag(_measurement_cov(setup)))
    options = {"cross": cfg.cross, "speed": cfg.speed, "rate": cfg.rate,
               "noise": cfg.noise, "fault_scale": tuple(scale),
               "noise_std": tuple(std), "refine": cfg.refine}
    vertices = None
    if cfg.mean_value:
        try:
            vertices = mean_value_vertices(aug, region_rad)
        except BadInputError:  # e.g. ZOH rules: no mean-value structure, rules only
            vertices = None
    return {"options": options, "vertices": vertices}


def kalman_noise(cfg: KalmanGainsConfig) -> NoiseSettings:
    """The noise settings of method ``kalman_gains``: ``cfg``'s, each one left out the
    rule's (:data:`~testbed.estimators.noise_rule.RULE`)."""
    given = {k: getattr(cfg, k) for k in KALMAN_NOISE_KEYS if getattr(cfg, k) is not None}
    return dataclasses.replace(RULE, **given)


def kalman_options(cfg: KalmanGainsConfig, setup: RobotFilterSetup,
                   params: RobotParameters) -> dict:
    """``options`` of method ``kalman_gains``: ``Q`` and ``R`` of :func:`kalman_noise` (the
    filters' covariances, :mod:`testbed.estimators.noise_rule`), ``alpha``, and the fault
    units :data:`FAULT_SCALE` of the certified cross-coupling bounds."""
    noise = kalman_noise(cfg)
    scale = tuple(FAULT_SCALE[f] for f in ("fa", "fs")[:setup.n_faults])
    return {"options": {"process": _process_cov(params, setup, noise),
                        "measurement": _measurement_cov(setup, noise), "alpha": cfg.alpha,
                        "fault_scale": scale}}


def synthesis_options(method: str, aug: AugmentedModel, setup: RobotFilterSetup,
                      params: RobotParameters, *, separation: SeparationConfig,
                      kalman_gains: KalmanGainsConfig, region_rad: float) -> dict:
    """The extra keyword arguments of :func:`observer.synthesize` for ``method`` ({} for
    the methods that need none from here)."""
    if method == "separation":
        return separation_options(separation, setup, aug, region_rad)
    if method == "kalman_gains":
        return kalman_options(kalman_gains, setup, params)
    return {}
