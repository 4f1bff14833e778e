"""The robot's steady-state Kalman filter of the linearised model (a baseline).

Steady-state Kalman filter (:class:`observer.filters.SteadyStateKalmanFilter`) of the
model linearised at ``thl = 0`` (``sin thl ~ thl``), discretised exactly (zero-order
hold, ``expm``), augmented with the faults; its gain from the DARE.  Its predictor
``A (I - K C)`` is Schur stable but far from normal (spectral radius 0.99, 2-norm ~24
on the robot), so switching it with the open-loop ``A`` on dropped samples can
diverge: on the robot's own model it stays stable with 10 % of the samples dropped
and diverges with 20 % (the EKF's time-varying covariance does not).

Its ``Q`` and ``R`` are those of :mod:`testbed.estimators.noise_rule` (the rule by
default; :class:`Kalman`'s keyword settings change them).  :class:`Kalman` is the
estimator ``kalman`` of the registry.
"""

from __future__ import annotations

import numpy as np

from observer.filters import SteadyStateKalmanFilter
from observer.numeric_cache import cached_solve_discrete_are
from testbed.estimators.compiled import use_kalman_loop
from testbed.estimators.noise_rule import (
    _N_MECH,
    RULE,
    FilterEstimator,
    NoiseSettings,
    RobotFilterSetup,
    _linear_continuous,
    _measurement_cov,
    _process_cov,
    _zoh,
)
from testbed.robot.parameters import STATE_NAMES, RobotParameters

__all__ = [
    "Kalman",
    "KalmanRule",
    "kalman_matrices",
    "robot_kalman",
]


def kalman_matrices(params: RobotParameters, setup: RobotFilterSetup
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` of the augmented model linearised at ``thl = 0`` (exact ZOH)."""
    n, nf = setup.n_state, setup.n_faults
    a_c, b_c = _linear_continuous(params)
    phi, gamma = _zoh(a_c, b_c[:, None], setup.sample_time)
    A = np.eye(n)
    A[:_N_MECH, :_N_MECH] = phi
    A[:_N_MECH, _N_MECH] = gamma[:, 0]  # fa adds to u
    B = np.zeros((n, 1))
    B[:_N_MECH] = gamma
    # z = [mech; accel] = G x + g u with accel = A_c[2:] mech + B_c[2:] (u + fa)
    G = np.zeros((6, n))
    G[:_N_MECH, :_N_MECH] = np.eye(_N_MECH)
    G[_N_MECH:, :_N_MECH] = a_c[2:]
    G[_N_MECH:, _N_MECH] = b_c[2:]
    g = np.concatenate([np.zeros(_N_MECH), b_c[2:]])[:, None]
    idx = [STATE_NAMES.index(o) for o in setup.outputs]
    C, D = G[idx].copy(), g[idx].copy()
    if nf == 2:
        C[setup.outputs.index(setup.sensor_fault_output), _N_MECH + 1] = 1.0
    return A, B, C, D


def robot_kalman(params: RobotParameters, setup: RobotFilterSetup,
                 noise: NoiseSettings = RULE) -> SteadyStateKalmanFilter:
    """The robot's steady-state Kalman filter (linearised at ``thl = 0``, exact ZOH), with
    the ``Q`` and ``R`` of ``noise`` (default: the rule); its DARE and ``expm`` through the
    on-disk cache (:mod:`observer.numeric_cache`: scipy's answers, read back bit for bit)."""
    A, B, C, D = kalman_matrices(params, setup)
    return SteadyStateKalmanFilter(A, B, C, D, _process_cov(params, setup, noise),
                                   _measurement_cov(setup, noise),
                                   dare_solver=cached_solve_discrete_are)


class Kalman(FilterEstimator):
    """The steady-state Kalman filter (:func:`robot_kalman`) behind the protocol: ``kalman``.

    Settings: those of :class:`~testbed.estimators.noise_rule.FilterEstimator`
    (``initial_std`` is unused: the gain is the steady one).  :meth:`run` is the filter's
    own loop, :meth:`step` one sample of it (the same arithmetic).  Its descriptor state
    takes the accelerations of the *linearised* model, the one it filters on.
    """

    name = "kalman"
    preset = "kalman"

    def _build(self) -> None:
        """The filter from the settings."""
        self.filter = robot_kalman(self.context.params, self.setup, self.noise)
        #: ``"compiled"`` or ``"numpy"``: the loop :meth:`run` uses
        self.loop = use_kalman_loop(self.filter)

    def reset(self) -> np.ndarray:
        """``x_{0|-1}``: the context's initial estimate."""
        self._x = self.x_initial.copy()
        return self._x.copy()

    def step(self, u_k: np.ndarray, y_k: np.ndarray) -> np.ndarray:
        """``x_{k+1|k} = A (x + K (y_k - C x - D u_k)) + B u_k`` (NaN channels skipped)."""
        self._x = self.filter.step(self._x, u_k, y_k)[0]
        return self._x.copy()

    def run(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Rows ``x_{k|k-1}`` over the record (the filter's loop)."""
        return self.filter.run(u, y, self.x_initial).x_pred

    def descriptor(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``z`` with the linearised model's accelerations, and ``y = C x + D u``."""
        a_c, b_c = _linear_continuous(self.context.params)
        mech = x[:, :_N_MECH]
        acc = mech @ a_c[2:].T + (u[:, 0] + x[:, _N_MECH])[:, None] * b_c[2:]
        return (np.concatenate([mech, acc], axis=1),
                x @ self.filter.C.T + u @ self.filter.D.T)


class KalmanRule(Kalman):
    """The Kalman filter on the untuned noise rule whatever tuned file is shipped:
    ``kalman_rule``."""

    name = "kalman_rule"
    preset = None
