"""The T-S observer as one of a run's estimators: observer (17) over a record.

Weights from the estimate (:func:`testbed.robot.premise.premise_from_estimate`) or, with
``observer.premise = "measured"``, from the true link angle.
"""

from __future__ import annotations

import numpy as np

from observer import FuzzyObserver, SynthesisResult
from observer.decomposition import AugmentedModel
from testbed.robot.premise import premise_from_estimate
from testbed.scenario import Scenario

__all__ = ["observe"]


def observe(scenario: Scenario, aug: AugmentedModel, synthesis: SynthesisResult,
            u: np.ndarray, y: np.ndarray, z_true: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Observer (17) over a record: ``X1h``, ``X2h``, ``yh`` and the weights.

    Parameters
    ----------
    scenario : Scenario
        Its ``[observer]``: the initial estimate and where the premise comes from.
    aug : AugmentedModel
        The augmented model (eq. 14-16) the gains were designed on.
    synthesis : SynthesisResult
        The gains; without them (infeasible) every estimate is NaN.
    u, y : (N, m), (N, p)
        What the sensors delivered, sample by sample (NaN: a dropped output).
    z_true : (N, n)
        The plant's descriptor state; only read for ``observer.premise = "measured"``.
    """
    N = u.shape[0]
    if not synthesis.feasible:
        nan = np.full
        return (nan((N, aug.n1), np.nan), nan((N, aug.Mt.shape[1]), np.nan),
                nan((N, aug.p), np.nan), nan((N, aug.q), np.nan))
    observer = FuzzyObserver(aug, synthesis.gains, premise_from_estimate)
    x1_initial = scenario.observer.initial_estimate
    # measured premise: weights from the true link angle, projected onto the convex set
    # like the estimate's (outside the sector they are not convex)
    weights = (premise_from_estimate(z_true[:, :4])
               if scenario.observer.premise == "measured" else None)
    traj = observer.run(u, y, x1_initial, weights)
    return traj.x1, traj.x2, traj.y, traj.weights
