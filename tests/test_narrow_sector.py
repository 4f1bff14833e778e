"""T-S rules on a narrower sector ``|thl| <= R`` (``[model] sector_rad``, docs/method.md
12.4 "A narrower sector"), on the observer's own model.

With ``R = 0.3`` the rules are ``rho = sin(R)/R`` and ``rho = 1``: they reproduce
``sin(thl)`` exactly inside the sector, and the per-rule Kalman gains of the tuned EKF's
noise model (alpha 0.999, ZOH) are certified by one ``P``, which no ``P`` does on the full
sector (tests/test_kalman_gains_swing.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from test_kalman_gains_swing import EKF_TUNED, step_figures

from observer import augmented_model, synthesize
from observer.lmi.kalman_gains import KalmanNoise, kalman_gains
from testbed.estimators.noise_rule import RobotFilterSetup, _measurement_cov, _process_cov
from testbed.robot.premise import (
    premise_from_estimate,
    sector_ok,
    sector_premise,
    sector_rho,
    sector_weights,
)
from testbed.robot.ts_model import continuous_dynamics, continuous_matrices, robot_ts_model

R = 0.3
T = 0.012
#: The shipped scenario's design (scenarios/paper_kalman_narrow.toml).
ALPHA, BETA = 0.999, 0.9983


def test_rule_values_and_their_range():
    assert sector_rho() == (0.0, 1.0)  # exactly the paper's rules at the default pi
    assert sector_rho(R) == (math.sin(R) / R, 1.0)
    for bad in (0.0, -0.1, 3.2, math.nan):
        with pytest.raises(ValueError, match=r"model\.sector_rad"):
            sector_rho(bad)
    assert sector_premise() is premise_from_estimate


def test_narrow_weights_reproduce_sin_inside_and_are_clipped_outside():
    x = np.linspace(-R, R, 20001)
    mu = sector_weights(x, R)
    rho = sector_rho(R)
    assert np.all(mu >= 0.0) and np.all(mu <= 1.0)
    np.testing.assert_allclose(mu.sum(axis=-1), 1.0, rtol=0, atol=1e-15)
    # (mu_1 rho_1 + mu_2 rho_2) x = sin(x): mu_2 divides by 1 - rho_1 ~ 0.015, so the
    # rounding of sinc (a few ulps) grows by about 1 / 0.015.
    np.testing.assert_allclose((mu @ np.array(rho)) * x, np.sin(x), rtol=0, atol=1e-14)
    assert sector_weights(R, R)[1] == pytest.approx(0.0, abs=1e-12)
    outside = np.array([0.31, 1.0, -2.0])
    assert np.all(sector_weights(outside, R)[:, 1] < 0.0)  # not convex outside: unclipped
    x1 = np.zeros((3, 6))
    x1[:, 1] = outside
    np.testing.assert_array_equal(premise_from_estimate(x1, sector_rad=R)[:, 1], 0.0)
    premise = sector_premise(R)
    for value in (0.0, 0.1, -0.29, 0.5):  # the per-step scalar path = the array path
        row = np.array([0.0, value, 0.0, 0.0, 0.0, 0.0])
        np.testing.assert_allclose(premise(row, None), premise_from_estimate(row[None],
                                   sector_rad=R)[0], rtol=0, atol=1e-15)
    assert sector_ok(np.array([0.0, R, -R]), R) and not sector_ok(np.array([0.0, 0.31]), R)


def test_narrow_euler_rules_are_derived_and_blend_to_the_ode(robot_parameters):
    """Rule ``i``'s link row carries ``k + rho_i m g h`` from the MJCF's parameters; one
    step of the blended descriptor model with the narrow weights is an Euler step of the
    ODE (the exact sin) anywhere in the sector."""
    p = robot_parameters
    model = robot_ts_model(p, T, sector_rad=R)
    for i, rho in enumerate(sector_rho(R)):
        assert model.A[i, 5, 1] == pytest.approx(-T * (p.stiffness + rho * p.mgh)
                                                 / p.link_inertia, rel=1e-14)
    rng = np.random.default_rng(3)
    for _ in range(100):
        x = rng.uniform([-3, -R, -5, -5], [3, R, 5, 5])
        u, fa = rng.uniform(-3, 3), rng.uniform(-1, 1)
        zc, z1_next = model.step(sector_weights(x[1], R), np.r_[x, 0, 0], np.array([u]),
                                 fa=np.array([fa]))
        f = continuous_dynamics(p, x, u, fa)
        np.testing.assert_allclose(zc[4:], f[2:], rtol=1e-10, atol=1e-10)
        np.testing.assert_allclose(z1_next, x + T * f, rtol=1e-12, atol=1e-12)


def test_narrow_zoh_rules_and_decomposition(robot_parameters):
    """ZOH: ``Qt_j``'s mechanical block is ``expm(A_c(rho_j) T)`` (eq. 9 with ``A12 = 0``)
    and the rule ``rho = 1`` and the rule-free ``Tt``, ``U`` are the full-sector model's (the
    ZOH input column of rule 1 depends on its ``rho``)."""
    zoh = robot_ts_model(robot_parameters, T, discretisation="zoh", sector_rad=R)
    aug, full = augmented_model(zoh), augmented_model(
        robot_ts_model(robot_parameters, T, discretisation="zoh"))
    for j, rho in enumerate(sector_rho(R)):
        a_c, _ = continuous_matrices(robot_parameters, rho)
        np.testing.assert_allclose(aug.Qt[j][:4, :4], scipy.linalg.expm(a_c * T),
                                   rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(aug.Qt[1], full.Qt[1])
    np.testing.assert_array_equal(aug.Rt[1], full.Rt[1])
    for name in ("Tt", "U"):
        np.testing.assert_array_equal(getattr(aug, name), getattr(full, name))


@pytest.fixture(scope="module")
def narrow(robot_parameters):
    """The ZOH model on ``|thl| <= R`` and the tuned EKF's ``Q``, ``R`` (noise-free
    sensors, the paper scenario's)."""
    aug = augmented_model(robot_ts_model(robot_parameters, T, discretisation="zoh",
                                         sector_rad=R))
    setup = RobotFilterSetup(T, ("motor_angle", "link_angle", "motor_velocity"),
                             "link_angle", np.zeros(3), np.zeros(3))
    return (aug, _process_cov(robot_parameters, setup, EKF_TUNED),
            _measurement_cov(setup, EKF_TUNED))


def test_kalman_gains_are_certified_on_the_narrow_sector(narrow):
    """One ``P`` certifies decay 0.9983 for the DARE gains at alpha 0.999, re-checked here
    at the returned point: every block ``[[-b^2 P, (P psi)'], [P psi, -P]]``,
    ``psi = Qt_j - W_j Tt_h``, at most ``-margin / 2``."""
    aug, Q, Rm = narrow
    result = synthesize(aug, "kalman_gains", BETA,
                        options={"process": Q, "measurement": Rm, "alpha": ALPHA})
    assert result.feasible, result.reason
    P, W = result.lyapunov["P"], result.gains
    np.testing.assert_allclose(W, kalman_gains(aug, KalmanNoise(Q, Rm, ALPHA)), rtol=1e-12)
    assert np.linalg.eigvalsh(P).min() >= 1.0 - 1e-9
    for j in range(aug.q):
        for h in range(aug.q):
            psi = aug.Qt[j] - W[j] @ aug.Tt[h]
            block = np.block([[-BETA**2 * P, (P @ psi).T], [P @ psi, -P]])
            assert np.linalg.eigvalsh(block).max() <= -result.margin / 2


def test_the_narrow_gains_are_fast_and_the_full_sector_ones_switch_apart(narrow,
                                                                      robot_parameters):
    """Each rule's linear error meets issue 17's step targets; on the full sector the same
    settings' switching cycle (26 samples of rule 1, 19 of rule 2) grows, so no ``P``
    exists there, while on the narrow sector it contracts."""
    aug, Q, Rm = narrow
    W = kalman_gains(aug, KalmanNoise(Q, Rm, ALPHA))
    psi = [aug.Qt[j] - W[j] @ aug.Tt[j] for j in range(aug.q)]
    for m in psi:
        settle, fa_after_fs, fs_after_fa = step_figures(m)
        assert settle <= 0.3 and fa_after_fs <= 0.05 and fs_after_fa <= 5e-3
    full = augmented_model(robot_ts_model(robot_parameters, T, discretisation="zoh"))
    W_full = kalman_gains(full, KalmanNoise(Q, Rm, ALPHA))
    for model, gains, grows in ((full, W_full, True), (aug, W, False)):
        p1, p2 = (model.Qt[j] - gains[j] @ model.Tt[j] for j in range(2))
        cycle = np.linalg.matrix_power(p1, 26) @ np.linalg.matrix_power(p2, 19)
        assert bool(np.abs(np.linalg.eigvals(cycle)).max() ** (1 / 45) > 1.0) is grows
