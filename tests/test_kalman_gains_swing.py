"""Why the per-rule Kalman gains of the tuned EKF's noise model cannot be certified
(docs/method.md 12.4, "Why the EKF is faster"), on the observer's own ZOH model.

The settings are the tuned EKF's of December 2026 (testbed/estimators/tuned/ekf.toml),
written out so that a re-tune does not change what is tested.
"""

from __future__ import annotations

import numpy as np
import pytest

from observer import augmented_model
from observer.lmi.kalman_gains import KalmanNoise, kalman_gains
from testbed.estimators.noise_rule import (
    NoiseSettings,
    RobotFilterSetup,
    _measurement_cov,
    _process_cov,
)
from testbed.robot.ts_model import robot_ts_model

#: testbed/estimators/tuned/ekf.toml's settings (best trial 38, 2026-12-16).
EKF_TUNED = NoiseSettings(motor_torque_std=2.06158129983017e-05,
                          link_torque_std=1.0453042737703721e-06,
                          fa_walk_std=0.0011027171069297674,
                          fs_walk_std=6.470896376116359e-05,
                          measurement_floor_std=1.96535728976577e-05)
STEPS = (0.3, 0.05)  # the paper scenario's fa (V) and fs (rad) steps
T = 0.012


@pytest.fixture(scope="module")
def zoh(robot_parameters):
    """ZOH augmented model, ``Q`` and ``R`` of the tuned EKF's settings (noise-free
    sensors, the paper scenario's)."""
    aug = augmented_model(robot_ts_model(robot_parameters, T, discretisation="zoh"))
    setup = RobotFilterSetup(T, ("motor_angle", "link_angle", "motor_velocity"),
                             "link_angle", np.zeros(3), np.zeros(3))
    return (aug, _process_cov(robot_parameters, setup, EKF_TUNED),
            _measurement_cov(setup, EKF_TUNED))


def error_matrices(zoh, alpha: float) -> list[np.ndarray]:
    """``Qt_j - W_j Tt_j`` of the DARE gains at ``alpha`` (``Tt`` is common)."""
    aug, Q, R = zoh
    W = kalman_gains(aug, KalmanNoise(Q, R, alpha))
    return [aug.Qt[j] - W[j] @ aug.Tt[j] for j in range(aug.q)]


def step_figures(psi: np.ndarray, n: int = 2000) -> tuple[float, float, float]:
    """Rule-frozen linear error after each fault step (docs/method.md 12.1): fs settle to
    5 % (s), fa peak after the fs step (V), fs peak after the fa step (rad)."""
    runs = []
    for i, size in enumerate(STEPS):
        e = np.zeros(psi.shape[0])
        e[psi.shape[0] - 2 + i] = -size
        rows = [e]
        for _ in range(n):
            rows.append(psi @ rows[-1])
        runs.append(np.array(rows))
    bad = np.nonzero(np.abs(runs[1][:, -1]) > 0.05 * STEPS[1])[0]
    return (bad[-1] + 1) * T, np.abs(runs[1][:, -2]).max(), np.abs(runs[0][:, -1]).max()


def test_plain_gains_keep_the_faults_apart_with_a_nearly_undamped_mode(zoh):
    """alpha = 1: a mode within 2e-4 of the unit circle, yet the fault steps settle fast
    and stay apart (the EKF's behaviour), because they hardly excite it."""
    psi = error_matrices(zoh, 1.0)
    w, V = np.linalg.eig(psi[1])
    slow = np.argmax(np.abs(w))
    assert np.abs(w[slow]) > 0.9998
    excitation = np.abs(np.linalg.inv(V)[slow, -2:]) * np.array(STEPS)
    assert excitation.max() < 1e-3
    settle, fa_after_fs, fs_after_fa = step_figures(psi[1])
    assert settle <= 0.3 and fa_after_fs <= 0.05 and fs_after_fa <= 5e-3


def test_switching_the_plain_gains_grows_so_no_common_p_exists(zoh):
    """26 samples of rule 1 then 19 of rule 2 grow: the joint spectral radius exceeds 1,
    so no P certifies any decay b < 1 (section 12.4), whatever the solver."""
    psi = error_matrices(zoh, 1.0)
    cycle = np.linalg.matrix_power(psi[0], 26) @ np.linalg.matrix_power(psi[1], 19)
    assert np.abs(np.linalg.eigvals(cycle)).max() ** (1 / 45) > 1.005
    assert max(np.abs(np.linalg.eigvals(p)).max() for p in psi) < 1.0


def test_prescribed_stability_that_stops_the_growth_costs_the_separation(zoh):
    """alpha = 0.99 makes the same cycle contract, and fs then settles beyond 0.3 s;
    alpha = 0.927 (the one measured) puts more than 0.05 V into fa after an fs step."""
    psi = error_matrices(zoh, 0.99)
    cycle = np.linalg.matrix_power(psi[0], 26) @ np.linalg.matrix_power(psi[1], 19)
    assert np.abs(np.linalg.eigvals(cycle)).max() ** (1 / 45) < 1.0
    assert step_figures(psi[1])[0] > 0.3
    assert step_figures(error_matrices(zoh, 0.927)[1])[1] > 0.05
