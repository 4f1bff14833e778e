"""observer.filters: the EKF and the steady-state Kalman filter on small linear models.

References are identities: the DARE residual, the gain formula, the Riccati recursion of
the EKF converging to the DARE solution, and the EKF on a linear model with P0 = P_dare
reproducing the steady-state filter sample by sample.
"""

import numpy as np
import pytest

from observer.exceptions import ArgumentTypeError, DimensionError, DivergenceError
from observer.filters import ExtendedKalmanFilter, SteadyStateKalmanFilter

# A damped oscillator plus a random-walk bias on its input (a 3-state fault model).
T = 0.05
A = np.array([[1.0, T, 0.0], [-0.4 * T, 1.0 - 0.2 * T, T], [0.0, 0.0, 1.0]])
B = np.array([[0.0], [T], [0.0]])
C = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
D = np.zeros((2, 1))
Q = np.diag([1e-6, 1e-5, 1e-4])
R = np.diag([1e-4, 4e-4])


def _linear_ekf() -> ExtendedKalmanFilter:
    return ExtendedKalmanFilter(
        lambda x, u: (A @ x + B @ u, A),
        lambda x, u: (C @ x + D @ u, C),
        Q, R, n_inputs=1,
    )


def _record(n=400, seed=1):
    rng = np.random.default_rng(seed)
    u = np.sin(0.3 * np.arange(n))[:, None]
    x = np.array([0.1, 0.0, 0.5])
    y = np.empty((n, 2))
    for k in range(n):
        y[k] = C @ x + rng.normal(0, np.sqrt(np.diag(R)))
        x = A @ x + B @ u[k] + rng.normal(0, np.sqrt(np.diag(Q)))
    return u, y


def test_kalman_gain_solves_the_dare():
    kf = SteadyStateKalmanFilter(A, B, C, D, Q, R)
    # residual relative to |P| at the level of double rounding in the products (~1e-16
    # per operation, a few dozen operations, P condition ~1e3)
    assert kf.riccati_residual() <= 1e-10 * np.max(np.abs(kf.P))
    expected = kf.P @ C.T @ np.linalg.inv(C @ kf.P @ C.T + R)
    np.testing.assert_allclose(kf.gain, expected, rtol=1e-10, atol=1e-14)
    assert np.all(np.linalg.eigvalsh(kf.P) > 0)
    # stabilising solution: the predictor's error matrix A (I - K C) is Schur stable
    assert np.max(np.abs(np.linalg.eigvals(A @ (np.eye(3) - kf.gain @ C)))) < 1.0


def test_ekf_covariance_converges_to_the_dare_solution():
    ekf = _linear_ekf()
    kf = SteadyStateKalmanFilter(A, B, C, D, Q, R)
    x, P = np.zeros(3), np.eye(3)
    for _ in range(3000):  # the Riccati recursion contracts at rate |eig A(I-KC)|^2 < 1
        x, P, _ = ekf.update(x, P, np.zeros(1), np.zeros(2))
        x, P = ekf.predict(x, P, np.zeros(1))
    np.testing.assert_allclose(P, kf.P, rtol=1e-8, atol=1e-14)


def test_ekf_on_a_linear_model_started_at_the_dare_is_the_steady_state_filter():
    u, y = _record()
    kf = SteadyStateKalmanFilter(A, B, C, D, Q, R)
    x0 = np.array([0.0, 0.0, 0.0])
    steady = kf.run(u, y, x0)
    ekf = _linear_ekf().run(u, y, x0, kf.P)
    # P stays at the fixed point, so both gains agree to rounding at every step
    np.testing.assert_allclose(ekf.x_pred, steady.x_pred, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ekf.y_pred, steady.y_pred, rtol=1e-9, atol=1e-12)


def test_estimate_at_k_has_not_used_y_k():
    u, y = _record(n=50)
    kf = SteadyStateKalmanFilter(A, B, C, D, Q, R)
    base = kf.run(u, y, np.zeros(3)).x_pred
    y2 = y.copy()
    y2[20] += 10.0
    changed = kf.run(u, y2, np.zeros(3)).x_pred
    np.testing.assert_array_equal(base[:21], changed[:21])  # x_{20|19} unchanged
    assert np.abs(changed[21] - base[21]).max() > 1e-3


@pytest.mark.parametrize("which", ["ekf", "kalman"])
def test_missing_sample_is_a_pure_prediction(which):
    u, y = _record(n=30)
    y[10] = np.nan
    y[15, 1] = np.nan  # one channel missing: only the other one updates
    if which == "ekf":
        kf = SteadyStateKalmanFilter(A, B, C, D, Q, R)
        traj = _linear_ekf().run(u, y, np.zeros(3), kf.P)
    else:
        traj = SteadyStateKalmanFilter(A, B, C, D, Q, R).run(u, y, np.zeros(3))
    np.testing.assert_allclose(traj.x_pred[11], A @ traj.x_pred[10] + B @ u[10], rtol=1e-12)
    assert np.all(np.isfinite(traj.x_pred))


def test_partial_sample_uses_the_subset_gain():
    kf = SteadyStateKalmanFilter(A, B, C, D, Q, R)
    y = np.array([[0.3, np.nan]])
    traj = kf.run(np.zeros((1, 1)), y, np.zeros(3))
    k1 = kf.P @ C[:1].T / (C[:1] @ kf.P @ C[:1].T + R[:1, :1])
    np.testing.assert_allclose(traj.x_next, A @ (k1[:, 0] * 0.3), rtol=1e-12)


def test_dimension_errors():
    with pytest.raises(DimensionError, match="measurement_cov"):
        ExtendedKalmanFilter(lambda x, u: (x, A), lambda x, u: (x, C), Q, np.eye(3)[:2])
    with pytest.raises(DimensionError, match="B, C, D"):
        SteadyStateKalmanFilter(A, B, C, np.zeros((3, 1)), Q, R)
    with pytest.raises(DimensionError, match="u, y"):
        SteadyStateKalmanFilter(A, B, C, D, Q, R).run(np.zeros((4, 1)), np.zeros((5, 2)),
                                                      np.zeros(3))


def _one_pass_ekf() -> ExtendedKalmanFilter:
    """:func:`_linear_ekf` with its output (D = 0) given as the matrix C: one pass a sample."""
    return ExtendedKalmanFilter(lambda x, u: (A @ x + B @ u, A), C, Q, R, n_inputs=1)


def _gappy_record():
    u, y = _record()
    y[10] = np.nan  # a pure prediction
    y[15::40, 1] = np.nan  # one channel: the subset gain
    return u, y


def test_one_pass_sample_is_the_separate_update_and_prediction():
    u, y = _gappy_record()
    x0, P0 = np.array([0.2, 0.0, 0.0]), np.eye(3)
    one, ref = _one_pass_ekf().run(u, y, x0, P0), _linear_ekf().run(u, y, x0, P0)
    # the same products grouped differently: rounding only (measured <= 1e-15 apart)
    for a, b in ((one.x_pred, ref.x_pred), (one.y_pred, ref.y_pred),
                 (one.p_pred_diag, ref.p_pred_diag), (one.x_next, ref.x_next)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("make", [_linear_ekf, _one_pass_ekf], ids=["separate", "one pass"])
def test_a_loop_of_step_is_run_bit_for_bit(make):
    u, y = _gappy_record()
    ekf = make()
    x, P = np.array([0.2, 0.0, 0.0]), np.eye(3)
    traj = ekf.run(u, y, x, P)
    for k in range(len(y)):
        np.testing.assert_array_equal(traj.x_pred[k], x)
        np.testing.assert_array_equal(traj.p_pred_diag[k], np.diag(P))
        x, P = ekf.step(x, P, u[k], y[k])
    np.testing.assert_array_equal(traj.x_next, x)


@pytest.mark.parametrize("p", [1, 2, 3, 4])
def test_small_inverse_is_the_inverse(p):
    from observer.ekf_fused import small_inverse

    rng = np.random.default_rng(p)
    M = rng.normal(size=(p, p))
    S = M @ M.T + 1e-3 * np.eye(p)
    np.testing.assert_allclose(small_inverse(S) @ S, np.eye(p), rtol=0, atol=1e-10)
    with pytest.raises(DivergenceError, match="singular"):
        small_inverse(np.zeros((p, p)))


def test_output_matrix_of_the_wrong_shape_is_refused():
    with pytest.raises(DimensionError, match="output"):
        ExtendedKalmanFilter(lambda x, u: (A @ x, A), C[:, :2], Q, R)
    with pytest.raises(ArgumentTypeError, match="output"):
        ExtendedKalmanFilter(lambda x, u: (A @ x, A), "C", Q, R)
