"""testbed.estimators.compiled: the compiled record loops against the numpy reference loops.

* the extension is built in a development install, and each shipped estimator uses it;
* T-S observer (both sectors, clipped weights), EKF and Kalman filter on a record with
  dropped samples and channels: the compiled loop equals numpy's to rounding; for the EKF
  "rounding" is measured, as the spread between numpy's own two forms of the filter;
* an estimate that overflows raises the same ``DivergenceError`` in both loops;
* ``TESTBED_LOOPS=numpy``, sizes the loops do not take, a nonlinear EKF output, another
  premise or transition (also one set after the hand-over) run numpy;
* the summary says which loop each estimator ran (a closed loop: numpy, bit for bit with
  what was fed back).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest_helpers import REFERENCE, assert_rounding_close, ekf_rounding_rtol

from observer import FuzzyObserver, augmented_model
from observer.exceptions import ArgumentTypeError, DivergenceError
from observer.filters import ExtendedKalmanFilter, SteadyStateKalmanFilter
from testbed.estimators import compiled
from testbed.estimators.base import EstimatorContext
from testbed.estimators.compiled import numpy_loops, use_kalman_loop, use_ts_loop
from testbed.estimators.registry import make
from testbed.estimators.ts import design_gains
from testbed.robot.parameters import RobotParameters
from testbed.robot.premise import sector_premise
from testbed.robot.ts_model import robot_ts_model
from testbed.run.pipeline import run_scenario
from testbed.scenario import load_scenario

#: Every test here but the first compares the compiled loops with numpy's: skipped where
#: they are not built (an install without a C compiler) or switched off; .ci/run fails
#: when they are not built.
pytestmark = pytest.mark.skipif(not compiled.compiled_enabled(),
                                reason="the compiled loops are not built or switched off")

PARAMS = RobotParameters(**REFERENCE)
T = 0.012
OUTPUTS = ("motor_angle", "link_angle", "motor_velocity")


def _context(sector_rad: float = math.pi, outputs=OUTPUTS) -> EstimatorContext:
    model = robot_ts_model(PARAMS, T, outputs=outputs, sensor_fault_output="link_angle",
                           sector_rad=sector_rad)
    return EstimatorContext(sample_time=T, params=PARAMS, model=model, outputs=outputs,
                            sensor_fault_output="link_angle", fault_names=("fa", "fs"),
                            noise_std=np.full(len(outputs), 1e-4),
                            quantisation=np.zeros(len(outputs)),
                            initial_estimate=np.array([0.01, -0.02, 0.0, 0.1, 0.05, 0.0]),
                            sector_rad=sector_rad)


def _record(n: int = 1500, seed: int = 1, amplitude: float = 1.5):
    """Outputs of the robot swung well past 0.3 rad (the EKF's RK4), a fault on each
    channel, whole samples and single channels dropped."""
    from testbed.estimators.ekf import rk4_step

    rng = np.random.default_rng(seed)
    t = np.arange(n) * T
    u = (amplitude * np.sin(2.0 * t))[:, None]
    x, y = np.zeros(4), np.empty((n, 3))
    for k in range(n):
        y[k] = [x[0], x[1] + (0.03 if t[k] > 9.0 else 0.0), x[2]]
        x, _ = rk4_step(PARAMS, x, u[k, 0], 0.2 if t[k] > 5.0 else 0.0, T)
    y += rng.standard_normal(y.shape) * 1e-4
    y[rng.random(n) < 0.1] = np.nan
    y[rng.random(n) < 0.1, 2] = np.nan
    y[rng.random(n) < 0.05, 0] = np.nan
    return u, y


@pytest.fixture(scope="module")
def record():
    return _record()


def _both(name: str, context: EstimatorContext, settings: dict):
    """The estimator built with the compiled loop, and with numpy's."""
    fast = make(name, context, settings)
    with numpy_loops():
        slow = make(name, context, settings)
    assert (fast.loop, slow.loop) == ("compiled", "numpy")
    return fast, slow


def test_the_extension_is_built():  # skipped with the others where it is not: .ci/run checks
    assert compiled.COMPILED, ("testbed/estimators/_loops.pyx is not built: reinstall "
                               "(pip install -e .) with a C compiler")
    assert compiled.compiled_enabled()


@pytest.mark.parametrize("sector_rad", [math.pi, 0.3])
def test_the_ts_loop_equals_numpys_to_rounding(record, sector_rad):
    u, y = record
    context = _context(sector_rad)
    gains = design_gains(augmented_model(context.model), method="decay", beta=0.95).gains
    fast, slow = _both("ts", context, {"gains": gains})
    fast.run(u, y)
    slow.run(u, y)
    a, b = fast.trajectory, slow.trajectory
    if sector_rad != math.pi:  # the link swings out of the narrow sector: weights clipped
        assert (b.weights[:, 1] == 0.0).any() and (b.weights[:, 1] > 0.5).any()
    for got, want in ((a.x1, b.x1), (a.x2, b.x2), (a.y, b.y), (a.weights, b.weights)):
        assert_rounding_close(got, want)
    assert_rounding_close(a.x1_next, b.x1_next)


def test_the_kalman_loop_equals_numpys_to_rounding(record):
    u, y = record
    fast, slow = _both("kalman", _context(), {})
    assert len(np.unique(np.isfinite(y), axis=0)) >= 4  # all, none, and subsets
    assert_rounding_close(fast.run(u, y), slow.run(u, y))


def test_the_ekf_loop_is_within_numpys_own_spread(record):
    """The compiled EKF is no farther from numpy's fused loop than numpy's own update +
    predict form of the same filter is (times 2, and never asked closer than
    ``ROUNDING_RTOL``): the filter starts at ``P0 / R ~ 1e6`` and rounds accordingly."""
    u, y = record
    fast, slow = _both("ekf", _context(), {})
    assert_rounding_close(fast.run(u, y), slow.run(u, y), rtol=ekf_rounding_rtol(slow, u, y))


def test_an_overflow_raises_the_same_error_in_both_loops(record):
    u, y = record
    context = _context()
    aug = augmented_model(context.model)
    gains = 40.0 * design_gains(aug, method="decay", beta=0.95).gains  # unstable
    messages = []
    for loop in ("compiled", "numpy"):
        observer = FuzzyObserver(aug, gains, sector_premise(math.pi))
        if loop == "numpy":
            with numpy_loops():
                assert use_ts_loop(observer) == "numpy"
        else:
            assert use_ts_loop(observer) == "compiled"
        with pytest.raises(DivergenceError) as err:
            observer.run(u, np.nan_to_num(y))
        messages.append(str(err.value))
    assert messages[0] == messages[1] and "at sample" in messages[0]


def test_the_environment_switches_to_numpy(record, monkeypatch):
    monkeypatch.setenv(compiled.ENV_VAR, "numpy")
    assert not compiled.compiled_enabled()
    for name in ("ts", "ekf", "kalman"):
        settings = {}
        if name == "ts":
            aug = augmented_model(_context().model)
            settings = {"gains": design_gains(aug, method="decay", beta=0.95).gains}
        assert make(name, _context(), settings).loop == "numpy"


def test_what_the_loops_do_not_take_runs_numpy():
    rng = np.random.default_rng(0)
    n = compiled._loops.MAX_SIZE + 1
    A = 0.5 * np.eye(n)
    big = SteadyStateKalmanFilter(A, np.ones((n, 1)), rng.standard_normal((2, n)),
                                  np.zeros((2, 1)), np.eye(n), np.eye(2))
    assert use_kalman_loop(big) == "numpy"
    # an EKF whose output is a function (the accelerations): no record loop at all
    outputs = ("motor_angle", "link_angle", "link_acceleration")
    ekf = make("ekf", _context(outputs=outputs), {})
    assert ekf.loop == "numpy"
    with pytest.raises(ArgumentTypeError, match="linear output"):
        ExtendedKalmanFilter.use_record_loop(ekf.filter, lambda *a: a)


def test_the_summary_names_each_estimators_loop():
    faults = [{"channel": "actuator", "start_s": 1.0, "end_s": 1.5, "magnitude": 0.3}]
    summary = run_scenario(load_scenario("paper", horizon_s=2.0, faults=faults,
                                         bounds={"steady_after_s": 0.2})).summary
    assert {n: e.loop for n, e in summary.estimators.items()} == dict.fromkeys(
        ("ts", "ekf", "kalman"), "compiled")
    assert summary.to_dict()["estimators"]["ekf"]["loop"] == "compiled"


def test_another_premise_or_transition_keeps_numpy(record):
    """The loops compute the sector premise and the robot's RK4 themselves: another premise,
    a RobotTransition subclass, one of another size, or either set after the hand-over,
    runs numpy (the numbers of the numpy loop, bit for bit)."""
    from testbed.estimators.ekf_transition import RobotTransition

    u, y = record
    context = _context()
    aug = augmented_model(context.model)
    gains = design_gains(aug, method="decay", beta=0.95).gains

    def halves(x1, u_k):
        return np.array([0.5, 0.5])

    assert use_ts_loop(FuzzyObserver(aug, gains, halves)) == "numpy"
    observer = FuzzyObserver(aug, gains, sector_premise(math.pi))
    assert use_ts_loop(observer) == "compiled"
    observer.premise = halves  # after the hand-over
    got = observer.run(u, y)
    want = FuzzyObserver(aug, gains, halves).run(u, y)
    np.testing.assert_array_equal(got.weights, want.weights)
    np.testing.assert_array_equal(got.x1, want.x1)

    class Shifted(RobotTransition):
        def __call__(self, x, u_k):
            x_next, F = super().__call__(x, u_k)
            return x_next + 1e-3, F

    ekf = make("ekf", context, {})
    f = ekf.filter
    n, substeps = f.n, f.transition.substeps
    other = ExtendedKalmanFilter(Shifted(PARAMS, T, n, substeps), f._fused.H, f.Q, f.R)
    assert compiled.use_ekf_loop(other, other.transition) == "numpy"
    small = RobotTransition(PARAMS, T, n - 1, substeps)
    assert compiled.use_ekf_loop(f, small) == "numpy"  # not the filter's own, nor its size
    assert compiled.use_ekf_loop(f, f.transition) == "compiled"
    with numpy_loops():
        reference = make("ekf", context, {})
    f.transition = f._fused.transition = reference.filter.transition  # after the hand-over
    np.testing.assert_array_equal(ekf.run(u, y), reference.run(u, y))
