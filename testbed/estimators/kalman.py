"""The robot's steady-state Kalman filter of the linearised model (a baseline).

Steady-state Kalman filter (:class:`observer.filters.SteadyStateKalmanFilter`) of the
model linearised at ``thl = 0`` (``sin thl ~ thl``), discretised exactly (zero-order
hold, ``expm``), augmented with the faults; its gain from the DARE.  Its predictor
``A (I - K C)`` is Schur stable but far from normal (spectral radius 0.99, 2-norm ~24
on the robot), so switching it with the open-loop ``A`` on dropped samples can
diverge: on the robot's own model it stays stable with 10 % of the samples dropped
and diverges with 20 % (the EKF's time-varying covariance does not).

Its ``Q`` and ``R`` are those of :mod:`testbed.estimators.noise_rule`.
"""

from __future__ import annotations

import numpy as np

from observer.filters import SteadyStateKalmanFilter
from testbed.estimators.noise_rule import (
    _N_MECH,
    RobotFilterSetup,
    _linear_continuous,
    _measurement_cov,
    _process_cov,
    _zoh,
)
from testbed.robot.parameters import STATE_NAMES, RobotParameters

__all__ = [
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


def robot_kalman(params: RobotParameters, setup: RobotFilterSetup) -> SteadyStateKalmanFilter:
    """The robot's steady-state Kalman filter (linearised at ``thl = 0``, exact ZOH)."""
    A, B, C, D = kalman_matrices(params, setup)
    return SteadyStateKalmanFilter(A, B, C, D, _process_cov(params, setup),
                                   _measurement_cov(setup))
