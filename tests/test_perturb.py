"""Perturbations of the plant's compiled model (testbed.plant.perturb) against hand-computed values.

References: the robot's parameters of docs/method.md section 8 (those of the MJCF); each scale
factor must change its parameter alone, both as read back from the compiled model and as
MuJoCo simulates it (its accelerations against the ODE with the expected parameters).
"""

from __future__ import annotations

import dataclasses
import hashlib

import mujoco
import numpy as np
import pytest
from conftest_helpers import REFERENCE

from testbed.errors import BadInputError, PlantModelError
from testbed.plant import DEFAULT_MJCF, FlexibleJointPlant
from testbed.plant.perturb import apply_perturbation, plant_parameters, relative_mismatch
from testbed.robot.parameters import (
    SCALED_FIELD,
    RobotParameters,
    check_model_form,
    read_robot_parameters,
)
from testbed.robot.ts_model import continuous_dynamics
from testbed.scenario import PerturbConfig

# Reference: docs/method.md section 8 (the values written in mjcf/flexible_joint_robot.xml).
NOMINAL = RobotParameters(**REFERENCE)
# Read back after the compiler and the parallel-axis sum: a few float roundings (~1e-16
# relative); 1e-12 allows them and catches any real change of a parameter.
RTOL = 1e-12


def compiled() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF))


def assert_parameters(actual: RobotParameters, expected: RobotParameters) -> None:
    for key, value in expected.to_dict().items():
        assert getattr(actual, key) == pytest.approx(value, rel=RTOL, abs=1e-15), key


@pytest.mark.parametrize("key", sorted(SCALED_FIELD))
@pytest.mark.parametrize("factor", [0.8, 1.1])
def test_each_factor_changes_exactly_its_parameter(key, factor):
    model = compiled()
    apply_perturbation(model, PerturbConfig(scale={key: factor}))
    field = SCALED_FIELD[key]
    expected = dataclasses.replace(NOMINAL, **{field: getattr(NOMINAL, field) * factor})
    assert_parameters(read_robot_parameters(model), expected)


@pytest.mark.parametrize("key", sorted(SCALED_FIELD))
def test_mujoco_simulates_the_scaled_parameter(key):
    # What matters is the physics: MuJoCo's accelerations at a state and input equal the
    # ODE of docs/method.md section 8 with the expected parameters.  The ODE's own terms are
    # evaluated in a different order than MuJoCo's (rounding ~1e-15 relative to the largest
    # torque); 1e-10 of the acceleration scale separates that from a 10 % change.
    plant = FlexibleJointPlant(perturbation=PerturbConfig(scale={key: 1.1}))
    field = SCALED_FIELD[key]
    expected = dataclasses.replace(NOMINAL, **{field: getattr(NOMINAL, field) * 1.1})
    state, u = np.array([0.3, -0.4, 1.2, -0.7]), 1.7
    plant.reset(*state)
    plant.set_input(u)
    accel = np.array(plant.accelerations())
    ode = continuous_dynamics(expected, state, u)[2:]
    np.testing.assert_allclose(accel, ode, rtol=0, atol=1e-10 * np.abs(ode).max())
    nominal = continuous_dynamics(NOMINAL, state, u)[2:]
    assert np.abs(accel - nominal).max() > 1e-3 * np.abs(ode).max()


def test_link_factors_combine_and_the_inertia_tensor_scales_uniformly():
    model = compiled()
    apply_perturbation(model, PerturbConfig(scale={"link_mass": 1.1, "com_distance": 0.9,
                                                   "link_inertia": 1.05}))
    expected = dataclasses.replace(NOMINAL, mass=0.231, com_distance=0.1395,
                                   link_inertia=9.765e-3)
    assert_parameters(read_robot_parameters(model), expected)
    # Hand computation: I_com = J_l - m h^2 = 9.765e-3 - 0.231 * 0.1395^2 = 5.26972...e-3,
    # from the file's 4.25475e-3: every principal inertia of the link scales by that ratio.
    body = model.body("link").id
    ratio = (9.765e-3 - 0.231 * 0.1395**2) / 4.25475e-3
    np.testing.assert_allclose(model.body_inertia[body], np.array([4.25475e-3, 4.25475e-3,
                                                                   1e-5]) * ratio, rtol=RTOL)
    # The centre of mass moved towards the axis along its offset, still straight below it.
    np.testing.assert_allclose(model.body_ipos[body], [0.0, 0.0, -0.1395], rtol=RTOL)
    check_model_form(model)  # still of the T-S form: scaling is a mismatch, not a new effect


def test_non_physical_factor_is_refused_in_one_line_and_changes_nothing():
    # m = 2 * 0.21 with h = 0.155 held needs I_com = 9.3e-3 - 0.42 * 0.155^2 < 0.
    model, fresh = compiled(), compiled()
    perturb = PerturbConfig(scale={"link_mass": 2.0})
    with pytest.raises(BadInputError) as err:
        apply_perturbation(model, perturb)
    message = str(err.value)
    assert message.startswith("plant.perturb.scale: link_mass = 2 makes the link's inertia "
                              "about its centre of mass non-positive")
    assert "\n" not in message
    for field in ("body_mass", "body_inertia", "body_ipos", "dof_armature", "dof_damping"):
        np.testing.assert_array_equal(getattr(model, field), getattr(fresh, field), field)


def test_perturbation_never_changes_the_observer_s_model():
    digest = hashlib.sha256(DEFAULT_MJCF.read_bytes()).hexdigest()
    perturb = PerturbConfig(scale={"link_mass": 1.1, "spring_stiffness": 0.9},
                            link_frictionloss_nm=0.01, link_damping_nms=0.002,
                            ctrl_limit_v=5.0)
    plant = FlexibleJointPlant(perturbation=perturb)
    assert read_robot_parameters(plant.model).mass == pytest.approx(0.231, rel=RTOL)
    # The observer's model, compiled separately from the same file, is the nominal one and
    # of the assumed form; the file itself is unchanged.
    assert_parameters(RobotParameters.from_mujoco(compiled()), NOMINAL)
    assert RobotParameters.from_mujoco(FlexibleJointPlant().model) == \
        RobotParameters.from_mujoco(compiled())
    assert hashlib.sha256(DEFAULT_MJCF.read_bytes()).hexdigest() == digest


def test_nominal_and_delay_only_perturbations_leave_the_plant_bit_for_bit():
    runs = []
    for perturb in (None, PerturbConfig(), PerturbConfig(measurement_delay_samples=2,
                                                         input_delay_samples=1)):
        plant = FlexibleJointPlant(perturbation=perturb)
        plant.reset(0.2, -0.1)
        plant.set_input(1.3, 0.2)
        plant.advance(500)
        runs.append(plant.descriptor_state())
    np.testing.assert_array_equal(runs[0], runs[1])
    np.testing.assert_array_equal(runs[0], runs[2])


def test_friction_runs_in_the_plant_and_is_refused_by_the_form_check(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # any MuJoCo warning would go to ./MUJOCO_LOG.TXT
    free = FlexibleJointPlant()
    plant = FlexibleJointPlant(perturbation=PerturbConfig(motor_frictionloss_nm=0.5,
                                                          link_frictionloss_nm=0.01))
    for p in (free, plant):
        p.set_input(3.0)  # K_tau u = 0.24 N m, below the motor's 0.5 N m of friction
        p.advance(2000)
    assert plant.check_warnings() == []
    assert np.all(np.isfinite(plant.descriptor_state()))
    # MuJoCo's friction loss is a soft constraint, so the motor creeps a little instead
    # of sticking: measured 0.13 rad against 2.2 rad without friction; 10 % is the bound.
    assert abs(plant.motor_angle()) < 0.1 * abs(free.motor_angle())
    read_robot_parameters(plant.model)  # the lenient reader takes the plant
    with pytest.raises(PlantModelError) as err:
        RobotParameters.from_mujoco(plant.model, source="plant.xml")
    assert str(err.value) == ("plant.xml: joint 'motor': friction loss is not in the T-S "
                              "model (frictionloss = 0.5 N m)")


def test_damping_adds_to_the_dofs():
    model = compiled()
    apply_perturbation(model, PerturbConfig(scale={"motor_damping": 2.0},
                                            motor_extra_damping_nms=0.01,
                                            link_damping_nms=0.003))
    params = read_robot_parameters(model)
    # B_v = 2 * 0.046 + 0.01 (scaled first, then added); B_l = 0 + 0.003.
    assert params.damping == pytest.approx(0.102, rel=RTOL)
    assert params.link_damping == pytest.approx(0.003, rel=RTOL)


def test_ctrl_saturation_clips_the_input():
    limited = FlexibleJointPlant(perturbation=PerturbConfig(ctrl_limit_v=1.0))
    free = FlexibleJointPlant()
    state = (0.1, 0.05, 0.3, -0.2)
    for u, fa, clipped in ((3.0, 0.0, 1.0), (0.5, 0.2, 0.7), (-0.4, -2.0, -1.0)):
        for plant, ctrl in ((limited, (u, fa)), (free, (clipped, 0.0))):
            plant.reset(*state)
            plant.set_input(*ctrl)
        # Same physics for |u + fa| within the limit, clipped beyond it: exactly equal.
        assert limited.accelerations() == free.accelerations()
    assert limited.u == -0.4 and limited.actuator_fault == -2.0  # the commands are kept


def test_plant_parameters_and_relative_mismatch():
    plant = FlexibleJointPlant(perturbation=PerturbConfig(scale={"link_mass": 1.1},
                                                          link_damping_nms=0.002,
                                                          ctrl_limit_v=4.0))
    read = plant_parameters(plant.model)
    assert set(read) == {"parameters", "unmodelled"}
    assert read["unmodelled"]["ctrl_range"] == [-4.0, 4.0]
    mismatch = relative_mismatch(read["parameters"], NOMINAL)
    assert mismatch["mass"] == pytest.approx(0.1, rel=1e-9)  # 0.231 / 0.21 - 1
    assert mismatch["link_damping"] is None  # undefined: the model has none
    others = {k: v for k, v in mismatch.items() if k not in ("mass", "link_damping")}
    assert max(abs(v) for v in others.values()) < 1e-12
    assert relative_mismatch(NOMINAL, NOMINAL) == dict.fromkeys(NOMINAL.to_dict(), 0.0)


def test_strong_physical_perturbation_raises_no_warning_under_random_control(tmp_path,
                                                                              monkeypatch):
    # As tests/test_mjcf.py does for the files: 3000 steps of ctrl uniform in [-12, 12] V,
    # on a plant far from the file (every factor at 0.5 or 1.5-2, friction, saturation).
    monkeypatch.chdir(tmp_path)
    perturb = PerturbConfig(
        scale={"link_mass": 1.5, "link_inertia": 1.2, "com_distance": 0.8,
               "spring_stiffness": 0.5, "motor_inertia": 0.5, "motor_damping": 2.0,
               "torque_constant": 2.0},
        motor_frictionloss_nm=0.05, link_frictionloss_nm=0.02, link_damping_nms=0.01,
        ctrl_limit_v=6.0)
    plant = FlexibleJointPlant(perturbation=perturb)
    rng = np.random.default_rng(20240601)
    for _ in range(3000):
        plant.set_input(rng.uniform(-12.0, 12.0))
        plant.advance(1)
    assert plant.check_warnings() == []
    assert np.all(np.isfinite(plant.descriptor_state()))
