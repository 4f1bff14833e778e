"""The T-S observer as one of a run's estimators: observer (17) over a record.

Weights from the estimate (:func:`testbed.robot.premise.premise_from_estimate`) or, with
``observer.premise = "measured"``, from the true link angle.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from observer import FuzzyObserver, SynthesisResult
from observer.decomposition import AugmentedModel
from testbed.robot.premise import (
    premise_from_estimate,
)
from testbed.scenario import Scenario

if TYPE_CHECKING:
    from testbed.run.simulate import PlantTrace

__all__ = [
    "observe",
]


def observe(scenario: Scenario, aug: AugmentedModel, synthesis: SynthesisResult,
            trace: PlantTrace) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Observer (17) over the record: ``X1h``, ``X2h``, ``yh`` and the weights."""
    N = trace.t.size
    if not synthesis.feasible:
        nan = np.full
        return (nan((N, aug.n1), np.nan), nan((N, aug.Mt.shape[1]), np.nan),
                nan((N, aug.p), np.nan), nan((N, aug.q), np.nan))
    observer = FuzzyObserver(aug, synthesis.gains, premise_from_estimate)
    x1_initial = scenario.observer.initial_estimate
    # measured premise: weights from the true link angle, projected onto the convex set
    # like the estimate's (outside the sector they are not convex)
    weights = (premise_from_estimate(trace.z_true[:, :4])
               if scenario.observer.premise == "measured" else None)
    traj = observer.run(trace.u, trace.y, x1_initial, weights)
    return traj.x1, traj.x2, traj.y, traj.weights
