"""testbed.estimators.ekf, .kalman: the robot's EKF and Kalman filter (issue 8), through the
registry (testbed.estimators.registry).

* the EKF's transition (RK4, 4 substeps) against an adaptive reference, and its Jacobian
  against central differences;
* the EKF on its own model (simulated with the same equations) converges to the true faults;
* the Kalman filter's matrices are the exact ZOH of the linearisation, its gain the DARE's;
* on the MuJoCo plant (paper scenario, first two windows, 36 s) the EKF estimates both faults.
"""

import numpy as np
import pytest
import scipy.integrate
from conftest_helpers import REFERENCE

from testbed.estimators.base import EstimatorContext
from testbed.estimators.ekf import RK4_SUBSTEPS, rk4_step
from testbed.estimators.ekf_transition import RobotTransition
from testbed.estimators.kalman import kalman_matrices, robot_kalman
from testbed.estimators.noise_rule import RobotFilterSetup
from testbed.estimators.registry import make, run_estimator
from testbed.robot.parameters import RobotParameters
from testbed.robot.ts_model import continuous_dynamics, robot_ts_model

# The reference robot of docs/method.md section 8.
PARAMS = RobotParameters(**REFERENCE)
T = 0.012
OUTPUTS = ("motor_angle", "link_angle", "motor_velocity")


def _setup(noise=(0.0, 0.0, 0.0)):
    return RobotFilterSetup(T, OUTPUTS, "link_angle", np.asarray(noise), np.zeros(3))


def _scalar_step(params, x, u, fa, sample_time, substeps=RK4_SUBSTEPS):
    """:class:`RobotTransition` (the EKF's) with rk4_step's signature."""
    step = RobotTransition(params, sample_time, 5, substeps)
    x_next, F = step(np.append(np.asarray(x, float), fa), np.array([u]))
    return x_next[:4], F[:4, :5]


#: The two implementations of the EKF's transition: the reference and the EKF's own.
STEPS = pytest.mark.parametrize("step", [rk4_step, _scalar_step], ids=["arrays", "scalars"])


@STEPS
def test_rk4_step_matches_an_adaptive_reference(step):
    x = np.array([0.4, -1.2, 2.0, -3.0])
    u, fa = 0.7, 0.3
    ref = scipy.integrate.solve_ivp(lambda _t, s: continuous_dynamics(PARAMS, s, u, fa),
                                    (0.0, T), x, method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
    got, _ = step(PARAMS, x, u, fa, T)
    # RK4 local error ~ (|lambda| h)^5 / 120 with |lambda| h ~ 0.04 at h = 3 ms: ~1e-9
    assert np.max(np.abs(got - ref)) <= 1e-9 * np.max(np.abs(ref))


@STEPS
def test_rk4_jacobian_is_the_derivative_of_the_step(step):
    x = np.array([0.4, -1.2, 2.0, -3.0])
    u, fa = 0.7, 0.3
    _, jac = step(PARAMS, x, u, fa, T)
    eps = 1e-6
    fd = np.empty((4, 5))
    for j in range(5):
        d = np.zeros(5)
        d[j] = eps
        hi = step(PARAMS, x + d[:4], u, fa + d[4], T)[0]
        lo = step(PARAMS, x - d[:4], u, fa - d[4], T)[0]
        fd[:, j] = (hi - lo) / (2 * eps)
    # central differences: truncation ~ eps^2 |f'''| ~ 1e-12, rounding ~ 1e-16 / eps ~ 1e-10
    np.testing.assert_allclose(jac, fd, rtol=1e-7, atol=1e-8)


# link damping B_l > 0 gives the g1 g4 monomial a nonzero coefficient (E A^2 E = A_33 E)
@pytest.mark.parametrize("params", [PARAMS, RobotParameters(**{**REFERENCE,
                                                               "link_damping": 0.02})],
                         ids=["robot", "link damping"])
@pytest.mark.parametrize("substeps", [1, 3, RK4_SUBSTEPS])
def test_scalar_transition_is_rk4_step(params, substeps):
    """The state bit for bit (the same operations), the Jacobian to rounding, the faults
    held (identity rows and columns past the mechanics)."""
    step = RobotTransition(params, T, 6, substeps)
    rng = np.random.default_rng(11)
    for x in rng.normal(0.0, 2.0, (25, 6)):
        u = rng.normal()
        mech, jac = rk4_step(params, x[:4], u, x[4], T, substeps)
        x_next, F = step(x, np.array([u]))
        np.testing.assert_array_equal(x_next[:4], mech)
        np.testing.assert_array_equal(x_next[4:], x[4:])
        # two groupings of the same sums of products: measured <= 7e-16 of the largest term
        np.testing.assert_allclose(F[:4, :5], jac, rtol=0, atol=2e-15 * np.abs(jac).max())
        np.testing.assert_array_equal(F[4:], np.eye(6)[4:])
        np.testing.assert_array_equal(F[:4, 5], np.zeros(4))


def test_scalar_transition_of_a_diverged_estimate_is_nan():
    x_next, F = RobotTransition(PARAMS, T, 6, RK4_SUBSTEPS)(np.full(6, np.inf), np.zeros(1))
    assert np.isnan(x_next).all() and np.isnan(F).all()


def _simulate_own_model(n=3300, noise=(0.0, 0.0, 0.0), seed=0):
    """The EKF's own equations (same RK4) with fa and fs steps; y = thm, thl + fs, wm."""
    t = np.arange(n) * T
    u = (0.5 * np.sin(0.5 * t) + 0.2 * np.sin(1.3 * t))[:, None]
    fa = np.where((t >= 5) & (t < 20), 0.3, 0.0)
    fs = np.where(t >= 10, 0.05, 0.0)
    rng = np.random.default_rng(seed)
    x = np.zeros(4)
    y = np.empty((n, 3))
    for k in range(n):
        y[k] = [x[0], x[1] + fs[k], x[2]] + rng.standard_normal(3) * np.asarray(noise)
        x, _ = rk4_step(PARAMS, x, u[k, 0], fa[k], T)
    return t, u, y, np.stack([fa, fs], axis=1)


def _context(noise=(0.0, 0.0, 0.0), params=PARAMS, outputs=OUTPUTS):
    model = robot_ts_model(params, T, outputs=outputs, sensor_fault_output="link_angle")
    return EstimatorContext(sample_time=T, params=params, model=model, outputs=tuple(outputs),
                            sensor_fault_output="link_angle", fault_names=("fa", "fs"),
                            noise_std=np.asarray(noise, float), quantisation=np.zeros(3),
                            initial_estimate=np.zeros(6))


def _run(name, t, u, y, noise=(0.0, 0.0, 0.0)):
    context = _context(noise)
    return run_estimator(make(name, context), u, y, context)


def test_ekf_on_its_own_model_converges_to_the_true_faults():
    t, u, y, f_true = _simulate_own_model()
    trace = _run("ekf_rule", t, u, y)  # the noise rule by name (the defaults are tuned)
    err = np.abs(trace.f_est - f_true)
    # no noise and the exact model: the error decays exponentially to zero (time constant
    # ~1.2 s, set by the fault random walk against the torque noise of the noise rule);
    # 15 s after the last change (t = 20 s) it is below 1e-7, 2e-6 of the fs step
    late = t > 35.0
    assert err[late].max() <= 1e-7
    # and before that, from 3 s after each onset (5 s: fa, 10 s: fs), inside the 5 % band
    for onset, nxt, col, step in ((5.0, 10.0, 0, 0.3), (10.0, 20.0, 1, 0.05)):
        seg = (t > onset + 3.0) & (t < nxt)
        assert err[seg, col].max() <= 0.05 * step


def test_ekf_with_dropped_samples_still_converges():
    t, u, y, f_true = _simulate_own_model()
    y[np.random.default_rng(5).random(t.size) < 0.2] = np.nan  # 20 % of samples dropped
    trace = _run("ekf_rule", t, u, y)
    assert np.all(np.isfinite(trace.z_est)) and np.all(np.isfinite(trace.f_est))
    # the same exponential decay as without drops (time-varying covariance): below 1e-6
    # 15 s after the last change
    assert np.abs(trace.f_est - f_true)[t > 35.0].max() <= 1e-6


def test_estimate_at_k_has_not_used_y_k():
    t, u, y, _ = _simulate_own_model(n=200)
    base = _run("ekf", t, u, y)
    y2 = y.copy()
    y2[100] += 0.1
    other = _run("ekf", t, u, y2)
    np.testing.assert_array_equal(base.z_est[:101], other.z_est[:101])
    np.testing.assert_array_equal(base.f_est[:101], other.f_est[:101])
    assert np.abs(other.f_est[101] - base.f_est[101]).max() > 0


def test_kalman_matrices_are_the_exact_zoh_of_the_linearisation():
    A, B, C, D = kalman_matrices(PARAMS, _setup())
    # the ZOH model's first rule row block (rho = 1) from robot_ts_model is the same Phi
    zoh = robot_ts_model(PARAMS, T, outputs=OUTPUTS, discretisation="zoh")
    np.testing.assert_allclose(A[:4, :4], zoh.A[1][:4, :4], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(B[:4], zoh.B[1][:4], rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(A[:4, 4], B[:4, 0], rtol=0, atol=0)  # fa enters as u
    np.testing.assert_array_equal(A[4:, 4:], np.eye(2))  # random-walk faults
    np.testing.assert_array_equal(C[:, 5], [0.0, 1.0, 0.0])  # Fs on the link angle
    np.testing.assert_array_equal(D, np.zeros((3, 1)))


def test_kalman_gain_is_the_dare_solution():
    kf = robot_kalman(PARAMS, _setup(noise=(2e-4, 2e-4, 2e-3)))
    # relative residual at rounding level (P spans ~1e-10 .. 1e-2: cond ~1e8)
    assert kf.riccati_residual() <= 1e-9 * np.max(np.abs(kf.P))
    S = kf.C @ kf.P @ kf.C.T + kf.R
    np.testing.assert_allclose(kf.gain, kf.P @ kf.C.T @ np.linalg.inv(S), rtol=1e-8,
                               atol=1e-12)
    assert np.max(np.abs(np.linalg.eigvals(kf.A @ (np.eye(6) - kf.gain @ kf.C)))) < 1.0


def test_unknown_baseline_is_rejected():
    with pytest.raises(ValueError, match="unknown"):
        _run("ukf", np.zeros(3), np.zeros((3, 1)), np.zeros((3, 3)))


@pytest.fixture(scope="module")
def paper_record():
    from testbed.run.build import build
    from testbed.run.pipeline import run_scenario
    from testbed.scenario import load_scenario, read_scenario_data, resolve_scenario_path

    # the first actuator and sensor windows only ([15, 30) and [20, 35)), 36 s
    data = read_scenario_data(resolve_scenario_path("paper"))
    scenario = load_scenario("paper", horizon_s=36.0, baselines=[],  # run below, once
                             faults=[data["faults"][0], data["faults"][2]])
    built = build(scenario)
    return scenario, built, run_scenario(scenario, built=built)


def test_ekf_estimates_the_paper_faults_on_the_mujoco_plant(paper_record):
    scenario, built, result = paper_record
    params = built.params
    rec = result.record
    context = _context(params=params, outputs=scenario.sampling.outputs)
    traces = {name: run_estimator(make(name, context), rec.u, rec.y, context)
              for name in ("ekf", "kalman")}
    t = rec.t
    err = np.abs(traces["ekf"].f_est - rec.f_true)
    # fa 0.3 V on [15, 30), fs 0.05 rad on [20, 35): from 2 s after each change to the
    # next one the error is inside the paper scenario's band (5 % of each step)
    bands = [scenario.bounds.band_rel * abs(f.magnitude) for f in scenario.faults]
    for onset, nxt in ((15.0, 20.0), (20.0, 30.0), (30.0, 35.0)):
        seg = (t > onset + 2.0) & (t < nxt)
        assert err[seg, 0].max() <= bands[0]
        assert err[seg, 1].max() <= bands[1]
    assert np.all(np.isfinite(traces["kalman"].f_est))
    assert traces["ekf"].cost_per_sample_us > 0


def test_scalar_rhs_is_continuous_dynamics():
    from testbed.estimators.ekf import _rhs

    rng = np.random.default_rng(3)
    for s in rng.normal(0.0, 2.0, (20, 4)):
        np.testing.assert_allclose(_rhs(PARAMS, s, 0.4), continuous_dynamics(PARAMS, s, 0.4),
                                   rtol=1e-14, atol=1e-14)  # same formula, same rounding


def test_shipped_ekf_is_the_separate_update_and_prediction_to_rounding():
    """The EKF's one-pass sample with its scalar RK4 against the same filter as separate
    update and prediction with rk4_step's arrays (dropped and partial samples included)."""
    from observer.filters import ExtendedKalmanFilter
    from testbed.estimators.ekf import robot_ekf
    from testbed.estimators.noise_rule import INITIAL_STD

    t, u, y, _ = _simulate_own_model(n=1500, noise=(2e-4, 2e-4, 2e-3))
    y[np.random.default_rng(2).random(t.size) < 0.1] = np.nan
    y[7::50, 1] = np.nan
    shipped = robot_ekf(PARAMS, _setup(noise=(2e-4, 2e-4, 2e-3)))
    H = shipped.output(np.zeros(6), np.zeros(1))[1]

    def transition(x, u):
        mech, phi = rk4_step(PARAMS, x[:4], float(u[0]), x[4], T)
        F = np.eye(6)
        F[:4, :5] = phi
        return np.concatenate([mech, x[4:]]), F

    separate = ExtendedKalmanFilter(transition, lambda x, u: (H @ x, H), shipped.Q, shipped.R)
    x0, P0 = np.zeros(6), np.diag(np.asarray(INITIAL_STD) ** 2)
    got, ref = shipped.run(u, y, x0, P0), separate.run(u, y, x0, P0)
    # both are ~1e-11 of each column's range from a long-double evaluation of the filter
    # (benchmarks/ekf_precision.py; here <= 6e-13 apart); a wrong grouping would differ in
    # the leading digits
    for a, b in ((got.x_pred, ref.x_pred), (got.y_pred, ref.y_pred),
                 (got.p_pred_diag, ref.p_pred_diag)):
        assert np.all(np.abs(a - b).max(axis=0) <= 1e-10 * np.abs(b).max(axis=0))
