"""The plant is not the model: perturbations, another MJCF, delays (issue 7, section 1)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest_helpers import REPO

from testbed.cli import main
from testbed.run.build import build
from testbed.run.pipeline import run_scenario
from testbed.scenario import load_scenario

MJCF = REPO / "mjcf"
SHORT = {"horizon_s": 4.0, "baselines": [],
         "faults": [{"channel": "actuator", "start_s": 1.0, "end_s": 3.0, "magnitude": 0.3}],
         "bounds": {"steady_after_s": 0.5}}  # steady samples in a 4 s run


@pytest.fixture(scope="module")
def nominal():
    return run_scenario(load_scenario("paper", **SHORT))


@pytest.fixture(scope="module")
def heavier():
    return run_scenario(load_scenario("paper", **SHORT,
                                      plant={"perturb": {"scale": {"link_mass": 1.1}}}))


def test_a_perturbation_changes_the_plant_read_back_and_never_the_model(nominal, heavier):
    s, n = heavier.summary, nominal.summary
    assert s.plant.parameters["mass"] == pytest.approx(1.1 * 0.21, rel=1e-12)
    assert s.model.parameters == n.model.parameters == n.plant.parameters
    assert s.model.mismatch["mass"] == pytest.approx(0.1, rel=1e-9)
    assert all(v == 0.0 for k, v in s.model.mismatch.items() if k != "mass")
    assert s.plant.perturb["scale"] == {"link_mass": 1.1}
    assert n.plant.perturb is None  # a nominal plant states no perturbation
    # The observer's gains come from the same nominal model: identical, bit for bit.
    np.testing.assert_array_equal(heavier.synthesis.gains, nominal.synthesis.gains)
    assert s.certificate.plant_matches_model is False
    assert n.certificate.plant_matches_model is True


def test_the_observer_s_model_is_built_from_the_unperturbed_file():
    plain = build(load_scenario("paper", **SHORT))
    perturbed = build(load_scenario("paper", **SHORT,
                                    plant={"perturb": {"scale": {"spring_stiffness": 0.8}}}))
    np.testing.assert_array_equal(perturbed.model.A, plain.model.A)
    assert perturbed.plant.model.tendon_stiffness[0] == pytest.approx(0.8 * 0.18)


def test_a_mismatched_run_differs_from_the_nominal_one(nominal, heavier):
    assert not np.array_equal(heavier.record.z_true, nominal.record.z_true)
    assert not np.array_equal(heavier.record.f_est, nominal.record.f_est)
    np.testing.assert_array_equal(heavier.record.u, nominal.record.u)  # open loop, same u


def test_a_measurement_delay_delivers_earlier_samples(nominal):
    """Open loop: the plant does not see the delay, so y is the nominal y shifted by d."""
    d = 2
    late = run_scenario(load_scenario(
        "paper", **SHORT, plant={"perturb": {"measurement_delay_samples": d}}))
    np.testing.assert_array_equal(late.record.z_true, nominal.record.z_true)
    np.testing.assert_array_equal(late.record.y[d:], nominal.record.y[:-d])
    assert np.isnan(late.record.y[:d]).all()


def test_an_input_delay_holds_the_plant_back_but_not_the_observer_s_input(nominal):
    late = run_scenario(load_scenario("paper", **SHORT,
                                      plant={"perturb": {"input_delay_samples": 1}}))
    np.testing.assert_array_equal(late.record.u, nominal.record.u)  # what was commanded
    assert not np.array_equal(late.record.z_true, nominal.record.z_true)


def test_a_plant_with_friction_runs_while_a_model_with_friction_is_refused(tmp_path, capsys):
    worn = MJCF / "flexible_joint_robot_worn.xml"
    nominal = MJCF / "flexible_joint_robot.xml"
    ok = load_scenario("paper", **SHORT, plant={"mjcf": str(worn)}, model={"mjcf": str(nominal)})
    result = run_scenario(ok)
    assert result.summary.plant.unmodelled["motor_frictionloss"] == pytest.approx(0.002)
    assert result.summary.model.parameters["link_damping"] == 0.0
    assert result.summary.plant.parameters["link_damping"] == pytest.approx(0.003)

    bad = tmp_path / "bad.toml"
    bad.write_text(f'name = "bad"\nhorizon_s = 4.0\n[plant]\nmjcf = "{nominal}"\n'
                   f'[model]\nmjcf = "{worn}"\n')
    rc = main(["run", str(bad), "--quiet", "--no-rrd", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1
    assert "model.mjcf" in err[0] and "friction loss is not in the T-S model" in err[0]
    assert not (tmp_path / "out").exists()


def test_robust_gains_from_a_scenario_box_do_not_remove_the_bias():
    """observer.robust_scale reaches the robust LMI (a certified kappa); on a plant with the
    spring 5 % soft the fa bias after settling is the decay design's to within 5 %: a model
    error is not an observer's to remove (README, section 5)."""
    faults = [{"channel": "actuator", "start_s": 10.0, "end_s": 20.0, "magnitude": 0.3}]
    common = {"horizon_s": 30.0, "baselines": [], "faults": faults,
              "plant": {"perturb": {"scale": {"spring_stiffness": 0.95}}}}
    robust = run_scenario(load_scenario("paper", **common, observer={
        "method": "robust", "beta": 0.95,
        "robust_scale": {"spring_stiffness": [0.95, 1.05]}})).summary
    decay = run_scenario(load_scenario("paper", **common)).summary
    assert robust.synthesis.feasible and robust.synthesis.kappa > 0
    assert robust.observer.robust_scale == {"spring_stiffness": [0.95, 1.05]}
    nominal = run_scenario(load_scenario("paper", **{**common, "plant": {}})).summary
    fa_robust = robust.signals["fa"].max_abs_error_after_settling
    fa_decay = decay.signals["fa"].max_abs_error_after_settling
    fa_nominal = nominal.signals["fa"].max_abs_error_after_settling
    # the mismatch's bias dominates (several times the Euler model's own error) ...
    assert fa_robust > 3 * fa_nominal
    # ... and is the same with robust gains: 5 % covers the two designs' transients
    assert fa_robust == pytest.approx(fa_decay, rel=0.05)
