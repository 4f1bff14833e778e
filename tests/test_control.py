"""Fault-tolerant control (issue 19): the law, the loop, its information pattern, metrics.

Short horizons throughout (a few seconds of simulated time). The scenario-level figures of
``ftc_actuator``, ``ftc_sensor`` and ``ftc_cross`` are checked by CI through their
``expect``; here each piece is checked against what it must compute.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from observer import FuzzyObserver, augmented_model
from testbed.control.analysis import loop_radius
from testbed.control.closed_loop import closed_loop
from testbed.control.feedback import EstimatorFeedback, InjectedFaults, NoFeedback
from testbed.control.law import (
    TrackingLaw,
    accommodated,
    corrected,
    feedforward,
    reference,
    saturate,
)
from testbed.control.metrics import control_summary, run_metrics
from testbed.estimators.registry import make
from testbed.plant.signals import FaultWindow
from testbed.robot.premise import premise_from_estimate
from testbed.robot.ts_model import continuous_dynamics
from testbed.run.build import build, design_observer
from testbed.scenario import BoundsConfig, load_scenario
from testbed.scenario.control import ControlConfig

T = 0.012


def _scenario(fault: str | None = "actuator", **control):
    """A 3 s run with one fault on [1, 2) s (none: no fault) and the ``[control]`` fields."""
    magnitude = 0.3 if fault == "actuator" else 0.05
    faults = [] if fault is None else [{"channel": fault, "start_s": 1.0, "end_s": 2.0,
                                        "magnitude": magnitude}]
    return load_scenario("sensor_only", horizon_s=3.0, faults=faults,
                         control={"compare": [], **control})


def _fault_effect(loop, healthy) -> float:
    """How far the fault moved the link: ``max |thl - thl_healthy|`` (no-fault loop)."""
    return float(np.max(np.abs(loop.z_true[:, 1] - healthy.z_true[:, 1])))


# ------------------------------------------------------------------ the law (C1)-(C5)


def test_reference_derivatives_are_those_of_the_sines():
    cfg = ControlConfig(amplitudes_rad=[0.3, 0.1], frequencies_rad_s=[0.5, 1.7],
                        phases_rad=[0.2, -1.0], offset_rad=0.05)
    t = np.linspace(0.0, 6.0, 60001)
    r = reference(cfg, t)
    assert r[0][0] == pytest.approx(0.05 + 0.3 * math.sin(0.2) + 0.1 * math.sin(-1.0))
    for n in range(4):  # each derivative is the numerical derivative of the one before
        numeric = np.gradient(r[n], t)[100:-100]
        assert np.max(np.abs(numeric - r[n + 1][100:-100])) < 1e-6


def test_feedforward_makes_the_nominal_model_follow_the_reference(robot_parameters):
    # (C2) is the nominal ODE's inverse: driven by u_ff alone from the trajectory's start,
    # the model's link angle is r (classical RK4, u_ff at the stages' times).
    cfg = ControlConfig(amplitudes_rad=[0.6, 0.2], frequencies_rad_s=[0.5, 2.0])
    p, h, n = robot_parameters, 1e-3, 4000
    ref = feedforward(cfg, p, np.arange(2 * n + 1) * (h / 2))  # every half step

    def rhs(j, x):  # at t = j h / 2
        return continuous_dynamics(p, x[None], ref.u_ff[j:j + 1], np.zeros(1))[0]

    x = np.array([ref.motor_angle[0], ref.r[0], ref.motor_velocity[0], ref.r1[0]])
    worst = 0.0
    for i in range(n):
        k1 = rhs(2 * i, x)
        k2 = rhs(2 * i + 1, x + h / 2 * k1)
        k3 = rhs(2 * i + 1, x + h / 2 * k2)
        k4 = rhs(2 * i + 2, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        worst = max(worst, abs(x[1] - ref.r[2 * i + 2]))
    assert worst < 1e-6
    off = feedforward(ControlConfig(feedforward=False), p, np.array([0.0, 1.0]))
    assert np.all(off.u_ff == 0.0) and np.array_equal(off.motor_angle, off.r)


def test_accommodation_subtracts_the_estimate_and_clips():
    assert accommodated(1.0, 0.3, None) == pytest.approx(0.7)
    assert accommodated(1.0, -0.3, 1.2) == 1.2
    assert saturate(-5.0, 2.0) == -2.0 and saturate(-5.0, None) == -5.0
    reading = np.array([0.1, 0.2, 0.3])
    fixed = corrected(reading, 1, 0.05)
    assert fixed[1] == pytest.approx(0.15) and reading[1] == 0.2  # a copy
    assert np.array_equal(corrected(reading, None, 0.05), reading)


def test_the_pd_law_term_by_term(robot_parameters):
    cfg = ControlConfig(motor_kp=2.0, motor_kd=0.5, link_kp=3.0, link_kd=0.25,
                        feedforward=False, amplitudes_rad=[0.0])
    ref = feedforward(cfg, robot_parameters, np.arange(3) * T)
    law = TrackingLaw(cfg, ref, ["motor_angle", "link_angle", "motor_velocity"], T)
    law.reset()
    # sample 0: r = 0, no previous link reading (no D of the link)
    assert law.command(0, np.array([0.1, 0.2, 0.4])) == pytest.approx(
        -2.0 * 0.1 - 0.5 * 0.4 - 3.0 * 0.2)
    # sample 1: the link's backward difference (0.26 - 0.2) / T enters with -kd_l
    assert law.command(1, np.array([0.1, 0.26, 0.4])) == pytest.approx(
        -2.0 * 0.1 - 0.5 * 0.4 - 3.0 * 0.26 - 0.25 * 0.06 / T)
    # a dropped sample: no error from any term, and no rate on the next
    assert law.command(2, np.full(3, np.nan)) == 0.0


# ------------------------------------------------------------------ the closed loop


@pytest.fixture(scope="module")
def actuator_run():
    """The 3 s actuator-fault scenario, its build and the T-S design."""
    s = _scenario(accommodate="ts", correct=[])
    built = build(s)
    aug = augmented_model(built.model)
    return s, built, aug, design_observer(s, built.model, aug=aug, params=built.params)


def test_without_feedback_the_motor_gets_the_command(actuator_run):
    s, built, _, _ = actuator_run
    loop = closed_loop(s, built.plant, built.params, NoFeedback())
    assert np.array_equal(loop.u[:, 0], loop.u_cmd) and not loop.interleaved
    assert loop.estimates is None


def test_the_oracle_cancels_the_injected_actuator_fault(actuator_run):
    s, built, _, _ = actuator_run
    none = closed_loop(s, built.plant, built.params, NoFeedback())
    true = closed_loop(s, built.plant, built.params, InjectedFaults())
    healthy_s = _scenario(None)
    healthy = closed_loop(healthy_s, build(healthy_s).plant, built.params, NoFeedback())
    assert np.array_equal(true.u[:, 0], true.u_cmd - true.f_true[:, 0])
    # the motor's voltage is u_cmd again (to rounding): the fault's effect is gone
    assert _fault_effect(true, healthy) < 1e-9 < 5e-3 < _fault_effect(none, healthy)


def test_the_estimator_in_the_loop_is_its_offline_run_on_the_record(actuator_run):
    # Information pattern: the controller got x_{k|k-1}; run offline over the loop's u
    # and y, the observer gives the same rows, bit for bit.
    s, built, aug, syn = actuator_run
    ts = make("ts", built.context, {"gains": syn.gains})
    feedback = EstimatorFeedback(ts, s.n_samples, name="ts")
    loop = closed_loop(s, built.plant, built.params, feedback)
    offline = FuzzyObserver(aug, syn.gains, premise_from_estimate).run(loop.u, loop.y)
    assert loop.interleaved and np.array_equal(loop.estimates, offline.x1)
    assert np.array_equal(loop.u[:, 0], loop.u_cmd - loop.estimates[:, 4])
    assert np.array_equal(loop.fa_hat, loop.estimates[:, 4])


def test_the_information_pattern_holds_with_delays_drops_and_noise():
    # the record's y is what the estimator was given (delayed, NaN where dropped): offline
    # over it the observer reproduces the estimates the controller used
    s = load_scenario("sensor_only", horizon_s=2.0, faults=[], control={"accommodate": "ts"},
                      plant={"perturb": {"measurement_delay_samples": 2,
                                         "input_delay_samples": 1}},
                      sampling={"drop_probability": 0.1,
                                "sensors": {"link_angle": {"noise_std": 1e-3}}})
    built = build(s)
    aug = augmented_model(built.model)
    syn = design_observer(s, built.model, aug=aug, params=built.params)
    feedback = EstimatorFeedback(make("ts", built.context, {"gains": syn.gains}),
                                 s.n_samples, name="ts")
    loop = closed_loop(s, built.plant, built.params, feedback)
    assert np.isnan(loop.y[:2]).all() and np.isnan(loop.y[2:]).any()
    offline = FuzzyObserver(aug, syn.gains, premise_from_estimate).run(loop.u, loop.y)
    assert np.array_equal(loop.estimates, offline.x1)
    # the controller read what the estimator was given: y_{k-d}, NaN where dropped
    assert np.array_equal(loop.link_measured, loop.y[:, 1], equal_nan=True)


def test_the_sensor_correction_reads_y_minus_fs_hat():
    s = _scenario("sensor", accommodate="true", actuator=False)
    built = build(s)
    none = closed_loop(s, built.plant, built.params, NoFeedback())
    true = closed_loop(s, built.plant, built.params, InjectedFaults())
    assert np.array_equal(true.fs_hat, true.f_true[:, 1])
    window = (true.t >= 1.0) & (true.t < 2.0)
    assert np.abs(true.link_measured - true.z_true[:, 1])[window].min() > 0.049  # faulty
    healthy_s = _scenario(None, accommodate="true", actuator=False)
    healthy = closed_loop(healthy_s, build(healthy_s).plant, built.params, NoFeedback())
    assert _fault_effect(true, healthy) < 1e-9 < 5e-3 < _fault_effect(none, healthy)


# ------------------------------------------------------------------ metrics and bounds


def test_run_metrics_over_the_run_and_a_window():
    t = np.arange(10) * 0.5
    ref = np.zeros(10)
    link = np.where((t >= 1.0) & (t < 3.0), 0.2, 0.0)
    u = np.linspace(-1.0, 3.5, 10)
    w = FaultWindow("fa", "step", 1.0, 3.0, 0.3)
    run = run_metrics("none", t, link, ref, u, [w], interleaved=False)
    assert run.tracking_rmse_rad == pytest.approx(math.sqrt(4 * 0.04 / 10))
    assert run.tracking_max_abs_rad == pytest.approx(0.2)
    assert (run.effort_max_abs_v, run.effort_max_time_s) == (3.5, 4.5)
    (win,) = run.windows
    assert (win.tracking_rmse_rad, win.effort_max_time_s) == (pytest.approx(0.2), 2.5)


def test_ratios_and_bounds_of_the_accommodated_run():
    t = np.arange(10) * 0.5
    w = FaultWindow("fa", "step", 1.0, 3.0, 0.3)
    runs = {name: run_metrics(name, t, np.full(10, e), np.zeros(10), np.ones(10), [w],
                              interleaved=False)
            for name, e in (("ts", 0.01), ("none", 0.05), ("true", 0.004))}
    cfg = ControlConfig(accommodate="ts", compare=["none", "true"])
    ok = control_summary(cfg, None, runs, BoundsConfig(tracking_rmse_ratio={"none": 0.3}))
    assert ok.windows[0].rmse_ratio == {"none": pytest.approx(0.2), "true": pytest.approx(2.5)}
    assert ok.passed and ok.failure is None
    bad = control_summary(cfg, None, runs, BoundsConfig(tracking_rmse_ratio={"true": 2.0},
                                                        effort_max_abs_v=2.0))
    assert not bad.passed
    assert bad.failure == "control: bounds.tracking_rmse_ratio.true exceeded: 2.5 > 2"


# ------------------------------------------------------------------ the linearised loop


@pytest.mark.parametrize("discretisation", ["euler", "zoh"])
def test_separation_holds_for_the_exact_model_only(discretisation):
    s = load_scenario("paper", baselines=[], observer={"discretisation": discretisation})
    built = build(s)
    aug = augmented_model(built.model)
    syn = design_observer(s, built.model, aug=aug, params=built.params)
    args = (ControlConfig(), built.params, aug, syn.gains, s.sampling.outputs, T)
    alone = loop_radius(*args, actuator=False, correct=False)
    fed_back = loop_radius(*args, actuator=True, correct=True)
    assert 0.97 < alone < 0.99
    if discretisation == "zoh":  # the error does not depend on u: the controller's own
        assert fed_back == pytest.approx(alone, abs=1e-9)
    else:  # the Euler model's error closes a loop through the sensor correction
        assert fed_back > 2.0
        assert loop_radius(*args, actuator=True, correct=False) < 0.99
