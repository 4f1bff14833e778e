"""The robot filters' shared pieces: the augmented state, its linearisation, and the noise rule.

Both baselines (:mod:`~testbed.estimators.ekf`, :mod:`~testbed.estimators.kalman`)
estimate ``x = [thm, thl, wm, wl, fa, (fs)]`` (:class:`RobotFilterSetup`) with the same
``Q`` and ``R``, from one rule for every scenario.

Noise rule (one rule for every scenario, never tuned per scenario)
------------------------------------------------------------------
* Measurement noise: channel ``j`` has variance ``sigma_j^2 + q_j^2 / 12 + r_0^2``, from
  the scenario's sensor noise std ``sigma_j`` and quantisation step ``q_j`` (uniform
  rounding error), plus a floor ``r_0`` = :data:`MEASUREMENT_FLOOR_STD` (1e-5 in the
  channel's SI unit) that keeps ``R > 0`` for noise-free sensors.
* Process noise on the mechanics: an unmodelled torque on each joint, white, std
  :data:`TORQUE_NOISE_STD_NM` = 1e-3 N m, held over a sample; its covariance is carried
  to ``[thm, thl, wm, wl]`` by the zero-order-hold integral of the model linearised at
  ``thl = 0`` (the same ``Q`` for both filters).
* Faults: random walks with per-sample increments of std :data:`FAULT_WALK_STD`
  (``fa``: 1e-2 V, ``fs``: 1e-3 rad), i.e. 1/30 and 1/50 of the paper scenario's steps.
* Initial covariance: :data:`INITIAL_STD` (0.1 rad, 1 rad/s, 1 V, 0.1 rad) squared on the
  diagonal; the initial estimate is the fuzzy observer's (zero unless
  ``observer.initial_estimate``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from testbed.robot.parameters import RobotParameters

__all__ = [
    "FAULT_WALK_STD",
    "INITIAL_STD",
    "MEASUREMENT_FLOOR_STD",
    "TORQUE_NOISE_STD_NM",
    "RobotFilterSetup",
]


#: Floor of every measurement's std (rad or rad/s), so that ``R > 0`` without noise.
MEASUREMENT_FLOOR_STD = 1e-5
#: Std of the unmodelled torque on each joint (N m), held over a sample.
TORQUE_NOISE_STD_NM = 1e-3
#: Per-sample std of the faults' random-walk increments.
FAULT_WALK_STD = {"fa": 1e-2, "fs": 1e-3}
#: Initial std of ``[thm, thl, wm, wl, fa, fs]``.
INITIAL_STD = (0.1, 0.1, 1.0, 1.0, 1.0, 0.1)

_N_MECH = 4  # [thm, thl, wm, wl]


@dataclass(frozen=True)
class RobotFilterSetup:
    """What both filters need besides the parameters: sampling and sensors."""

    sample_time: float
    outputs: tuple[str, ...]
    sensor_fault_output: str | None
    noise_std: np.ndarray
    quantisation: np.ndarray

    @property
    def n_faults(self) -> int:
        """1 (``fa``) or 2 (``fa, fs``)."""
        return 1 if self.sensor_fault_output is None else 2

    @property
    def n_state(self) -> int:
        """Length of the augmented state ``[thm, thl, wm, wl, fa, (fs)]``."""
        return _N_MECH + self.n_faults


def _mech_jacobian(params: RobotParameters, x: np.ndarray) -> np.ndarray:
    """``d [wm, wl, am, al] / d [thm, thl, wm, wl, fa]`` at ``x`` (4 x 5)."""
    p = params
    jm, jl = p.motor_inertia, p.link_inertia
    return np.array([
        [0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, 0.0],
        [-p.stiffness / jm, p.stiffness / jm, -p.damping / jm, 0.0, p.gear / jm],
        [p.stiffness / jl, -(p.stiffness + p.mgh * np.cos(x[1])) / jl, 0.0,
         -p.link_damping / jl, 0.0],
    ])


def _linear_continuous(params: RobotParameters) -> tuple[np.ndarray, np.ndarray]:
    """``A_c`` (4x4) and the input column ``B_c`` (4,) of the model linearised at 0."""
    jac = _mech_jacobian(params, np.zeros(_N_MECH))
    return jac[:, :_N_MECH], jac[:, _N_MECH]


def _zoh(a_c: np.ndarray, b_c: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(expm(A_c T), int_0^T expm(A_c s) ds B_c)``."""
    n, m = b_c.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a_c, b_c
    phi = scipy.linalg.expm(big * T)
    return phi[:n, :n], phi[:n, n:]


def _process_cov(params: RobotParameters, setup: RobotFilterSetup) -> np.ndarray:
    """``Q`` of the module's noise rule (augmented state)."""
    a_c, _ = _linear_continuous(params)
    torque_in = np.zeros((_N_MECH, 2))
    torque_in[2, 0] = 1.0 / params.motor_inertia
    torque_in[3, 1] = 1.0 / params.link_inertia
    _, gamma = _zoh(a_c, torque_in, setup.sample_time)
    Q = np.zeros((setup.n_state, setup.n_state))
    Q[:_N_MECH, :_N_MECH] = TORQUE_NOISE_STD_NM**2 * gamma @ gamma.T
    Q[_N_MECH, _N_MECH] = FAULT_WALK_STD["fa"] ** 2
    if setup.n_faults == 2:
        Q[_N_MECH + 1, _N_MECH + 1] = FAULT_WALK_STD["fs"] ** 2
    return Q


def _measurement_cov(setup: RobotFilterSetup) -> np.ndarray:
    """``R`` of the module's noise rule: ``sigma^2 + q^2/12 + r_0^2`` per channel."""
    var = (np.asarray(setup.noise_std, float) ** 2 + np.asarray(setup.quantisation, float) ** 2
           / 12.0 + MEASUREMENT_FLOOR_STD**2)
    return np.diag(var)
