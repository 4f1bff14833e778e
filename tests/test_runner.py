"""The closed loop: sampling, fault injection, determinism, and the paper's claim on MuJoCo."""

import numpy as np
import pytest
from conftest_helpers import assert_rounding_close

from testbed.plant import DEFAULT_MJCF
from testbed.robot.parameters import RobotParameters
from testbed.robot.ts_model import continuous_dynamics
from testbed.run.pipeline import run_scenario
from testbed.scenario import load_scenario


@pytest.fixture(scope="module")
def paper_run():
    return run_scenario(load_scenario("paper"))


def _strip_wall_clock(summary: dict) -> dict:
    out = {k: v for k, v in summary.items() if k != "timing"}
    out["synthesis"] = {k: v for k, v in summary["synthesis"].items()
                        if not k.endswith("_time_s")}
    out["estimators"] = {name: {k: v for k, v in e.items() if k != "cost_per_sample_us"}
                         for name, e in summary["estimators"].items()}
    return out


def test_paper_claim_holds_on_the_mujoco_plant(paper_run):
    """Every fault estimate settles within 5 % of its step in <= 0.3 s (paper, section 4)."""
    s = paper_run.summary.to_dict()
    assert s["pass"] and s["sector_ok"]
    assert len(s["faults"]) == 8
    for f in s["faults"]:
        assert f["settle_time_s"] is not None and f["settle_time_s"] <= 0.3, f


def test_outputs_are_the_plant_state_plus_faults(paper_run):
    rec = paper_run.record
    idx = [rec.state_names.index(o) for o in rec.output_names]
    expected = rec.z_true[:, idx].copy()
    expected[:, rec.output_names.index("link_angle")] += rec.f_true[:, 1]
    np.testing.assert_array_equal(rec.y, expected)  # no noise in this scenario: exact
    # the actuator fault is 0.3 V exactly inside its windows
    t = rec.t
    inside = ((t >= 15) & (t < 30)) | ((t >= 45) & (t < 60))
    np.testing.assert_array_equal(rec.f_true[:, 0], np.where(inside, 0.3, 0.0))


def test_true_weights_reproduce_the_sine_exactly(paper_run):
    """mu_1 rho_1 + mu_2 rho_2 = sin(thl)/thl: the sector is exact (docs/method.md section 8)."""
    rec = paper_run.record
    thl = rec.z_true[:, 1]
    np.testing.assert_allclose(rec.mu_true[:, 1] * thl, np.sin(thl), rtol=1e-12, atol=1e-15)
    assert np.allclose(rec.mu_est.sum(axis=1), 1.0)


def test_sampled_accelerations_are_the_ode_at_the_sample(paper_run):
    """z5, z6 at t_k equal the ODE's right-hand side at (z1..z4)_k with u_k + fa_k applied.

    This is what the algebraic rows of eq. (43) say; MuJoCo's qacc and the ODE of
    docs/method.md section 8 are independent computations (rtol 1e-9: floating-point only).
    """
    import mujoco

    rec = paper_run.record
    params = RobotParameters.from_mujoco(mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF)))
    rhs = continuous_dynamics(params, rec.z_true[:, :4], rec.u[:, 0], rec.f_true[:, 0])
    np.testing.assert_allclose(rec.z_true[:, 4:6], rhs[:, 2:4], rtol=1e-9, atol=1e-9)


def test_same_scenario_same_summary_bit_for_bit():
    s = load_scenario("noisy_sensors", horizon_s=70.0)
    a = run_scenario(s)
    b = run_scenario(s)
    assert _strip_wall_clock(a.summary.to_dict()) == _strip_wall_clock(b.summary.to_dict())
    np.testing.assert_array_equal(a.record.y, b.record.y)
    c = run_scenario(load_scenario("noisy_sensors", horizon_s=70.0, seed=8))
    assert not np.array_equal(a.record.y, c.record.y)


def test_dropped_samples_are_nan_and_the_observer_predicts_through_them():
    s = load_scenario("sensor_only", horizon_s=30.0, sampling={"drop_probability": 0.2})
    rec = run_scenario(s).record
    dropped = np.isnan(rec.y).all(axis=1)
    assert 0.1 < dropped.mean() < 0.3
    assert np.all(np.isfinite(rec.z_est)) and np.all(np.isfinite(rec.f_est))


def test_stuck_sensor_freezes_the_reading():
    rec = run_scenario(load_scenario("stuck_sensor")).record
    c = rec.output_names.index("link_angle")
    stuck = (rec.t >= 15.0) & (rec.t < 25.0)
    frozen = rec.y[stuck, c]
    assert np.all(frozen == frozen[0])
    # the effective additive fault is the frozen reading minus the true angle
    np.testing.assert_allclose(rec.f_true[stuck, 1], frozen - rec.z_true[stuck, 1], atol=0)


def test_leaving_the_sector_is_reported():
    res = run_scenario(load_scenario("sector_exit", horizon_s=25.0))
    assert res.summary.sector_ok is False and res.summary.passed is False
    assert "left the sector" in res.summary.failure


def test_the_paper_theorem_is_not_solved_by_every_run(paper_run):
    """Theorem (31) does not depend on the run: a sweep member does not pay for it; the CLI
    asks for it once and hands it in (tests/test_cli.py checks it is in summary.json)."""
    assert paper_run.summary.paper_theorem is None
    assert "paper_theorem" not in paper_run.summary.to_dict()


def test_observer_offline_equals_the_interleaved_loop(paper_run):
    """The observer never feeds back into the plant, so running (17) over the record after
    the physics gives the interleaved loop's numbers: re-run step by step and compare (to
    rounding: the run's loop is the compiled one, step() numpy's)."""
    from observer import FuzzyObserver, augmented_model
    from testbed.robot.premise import premise_from_estimate
    from testbed.run.build import build

    rec = paper_run.record
    aug = augmented_model(build(load_scenario("paper")).model)
    obs = FuzzyObserver(aug, paper_run.synthesis.gains, premise_from_estimate)
    x = np.zeros(aug.n1)
    for k in range(0, 600):
        assert_rounding_close(np.concatenate([rec.z_est[k, : aug.r], rec.f_est[k]]), x)
        x, *_ = obs.step(x, rec.u[k], rec.y[k])


def test_the_bounds_can_judge_a_baseline_instead_of_the_ts_observer():
    """bounds.judge = "ekf": faults and signals are the EKF's, the same numbers as its
    entry in estimators; the T-S observer's metrics stay under estimators.ts."""
    faults = [{"channel": "actuator", "start_s": 1.0, "end_s": 3.0, "magnitude": 0.3}]
    s = run_scenario(load_scenario("paper", horizon_s=4.0, faults=faults, baselines=["ekf"],
                                   bounds={"judge": "ekf", "steady_after_s": 0.5})).summary
    assert s.judged_by == "ekf"
    ekf = s.estimators["ekf"]
    assert [f.settle_time_s for f in s.faults] == [e.settle_time_s for e in ekf.events]
    assert s.signals["fa"].max_abs_error_after_settling == \
        ekf.signals["fa"]["max_abs_error_after_settling"]
    assert s.signals["fa"].rmse != s.estimators["ts"].signals["fa"]["rmse"]


def test_judging_a_baseline_the_scenario_does_not_run_is_refused():
    from testbed.scenario import ScenarioError

    with pytest.raises(ScenarioError, match=r"bounds\.judge"):
        load_scenario("paper", baselines=[], bounds={"judge": "kalman"})
