"""A user estimator: a linear Luenberger observer with fault states, by pole placement.

It is written against the estimator protocol (docs/estimators.md) and nothing else of the
testbed's internals but two helpers: the nominal model linearised at ``thl = 0`` and
discretised exactly (zero-order hold), augmented with the faults as constants
(``testbed.estimators.kalman.kalman_matrices``), ``x+ = A x + B u``, ``y = C x + D u``.
The predictor

    x_{k+1|k} = A x_{k|k-1} + B u_k + L (y_k - C x_{k|k-1} - D u_k)

has its six poles (the eigenvalues of ``A - L C``) placed at
``pole_radius * (1, 1 - spread/5, ..., 1 - spread)`` (``scipy.signal.place_poles``). A
channel missing from ``y_k`` (NaN) contributes no innovation.

A scenario names it as ``baselines = ["luenberger.py:Luenberger"]`` (the file beside the
scenario, see ``luenberger_scenario.toml``), and ``[estimator_settings.luenberger]`` sets
``pole_radius`` and ``spread``; ``testbed tune`` searches the ``tunables``.

Run as a script it checks itself against the contract: ``python examples/luenberger.py``.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import scipy.signal

from testbed.estimators import EstimatorBase, EstimatorContext, Tunable
from testbed.estimators.kalman import kalman_matrices
from testbed.estimators.noise_rule import filter_setup


class Luenberger(EstimatorBase):
    """Luenberger observer of ``[thm, thl, wm, wl, fa, (fs)]``, poles by placement."""

    name = "luenberger"
    tunables: ClassVar[dict[str, Tunable]] = {"pole_radius": Tunable(0.5, 0.99),
                                              "spread": Tunable(0.0, 0.3)}

    def __init__(self, context: EstimatorContext, *, pole_radius: float = 0.95,
                 spread: float = 0.1) -> None:
        super().__init__(context)
        if not 0.0 < pole_radius < 1.0 or not 0.0 <= spread < 1.0:
            raise ValueError(f"pole_radius in (0, 1) and spread in [0, 1), got "
                             f"{pole_radius}, {spread}")
        self.A, self.B, self.C, self.D = kalman_matrices(context.params, filter_setup(context))
        n = self.A.shape[0]
        poles = pole_radius * (1.0 - spread * np.arange(n) / (n - 1))
        self.L = scipy.signal.place_poles(self.A.T, self.C.T, poles).gain_matrix.T
        self._x = self.reset()

    def reset(self) -> np.ndarray:
        """``x_{0|-1}``: the context's initial estimate."""
        self._x = np.array(self.context.initial_estimate, dtype=float)
        return self._x.copy()

    def step(self, u_k: np.ndarray, y_k: np.ndarray) -> np.ndarray:
        """Consume ``(u_k, y_k)``; return ``x_{k+1|k}``."""
        u_k = np.asarray(u_k, dtype=float).reshape(-1)
        innovation = np.asarray(y_k, dtype=float) - self.C @ self._x - self.D @ u_k
        innovation[np.isnan(innovation)] = 0.0  # a dropped channel: no correction
        self._x = self.A @ self._x + self.B @ u_k + self.L @ innovation
        return self._x.copy()


if __name__ == "__main__":
    from testbed.estimators import check

    problems = check(Luenberger)
    print("Luenberger conforms to the estimator contract" if not problems
          else "\n".join(problems))
    raise SystemExit(1 if problems else 0)
