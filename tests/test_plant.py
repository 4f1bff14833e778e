"""The MuJoCo plant against the ODE of docs/method.md section 8, and its named-access contract."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest
from conftest_helpers import REFERENCE, REPO
from scipy.integrate import solve_ivp

from testbed.errors import BadInputError
from testbed.plant import DEFAULT_MJCF, FlexibleJointPlant
from testbed.robot.parameters import RobotParameters

# Reference parameters: docs/method.md section 8 (conftest_helpers.REFERENCE).
J_M, J_L, K, B_V, K_TAU, M, H, G = (REFERENCE[k] for k in (
    "motor_inertia", "link_inertia", "stiffness", "damping", "gear", "mass", "com_distance",
    "gravity"))
T_SAMPLE = 0.012
STEPS_PER_SAMPLE = 12
SCENE = REPO / "mjcf" / "scene.xml"


def ode(_t, x, u):
    """docs/method.md section 8: J_m thm'' = -k(thm-thl) - B_v thm' + K_tau (u+fa); ..."""
    thm, thl, wm, wl = x
    return [
        wm,
        wl,
        (-K * (thm - thl) - B_V * wm + K_TAU * u) / J_M,
        (K * (thm - thl) - M * G * H * np.sin(thl)) / J_L,
    ]


def sample_input(k):
    """Sinusoidal input (V) at sample k; amplitude chosen so |thl| reaches ~0.3 rad."""
    t = k * T_SAMPLE
    return 1.5 * np.sin(2.0 * t) + 0.5 * np.sin(7.0 * t)




def max_error_against_ode(integrator: str, seconds: float = 10.0) -> float:
    """Largest angle error of the plant vs solve_ivp over ``seconds``.

    The input is held constant over each 12 ms sample (set_input then advance(12)), and the
    reference integrates the ODE over each sample with that same constant input, so both
    solve the same initial-value problem and the difference is the integrator's error only
    (a smooth u(t) would add the O(dt) error of MuJoCo holding ctrl over each 1 ms step).
    """
    plant = FlexibleJointPlant(integrator=integrator)
    x = np.array([0.1, -0.05, 0.0, 0.0])
    plant.reset(*x)
    err = 0.0
    peak = 0.0
    for k in range(round(seconds / T_SAMPLE)):
        u = sample_input(k)
        plant.set_input(u)
        plant.advance(STEPS_PER_SAMPLE)
        sol = solve_ivp(ode, (0.0, T_SAMPLE), x, args=(u,), method="DOP853",
                        rtol=1e-10, atol=1e-12)
        x = sol.y[:, -1]
        err = max(err, abs(plant.motor_angle() - x[0]), abs(plant.link_angle() - x[1]))
        peak = max(peak, abs(x[1]))
    assert peak > 0.05, "the test input must move the link noticeably"
    return err


def test_rk4_plant_matches_the_ode():
    err = max_error_against_ode("RK4")
    # Requirement: < 1e-3 rad over 10 s.  RK4's global error is O(h^4); at h = 1 ms with
    # these time constants it measures ~5e-11 rad, so 1e-8 leaves 200x margin while still
    # catching a wrong parameter or a first-order integrator (see the next test).
    assert err < 1e-3
    assert err < 1e-8


def test_implicitfast_is_only_first_order():
    # Documents why the MJCF uses RK4: implicitfast (and Euler, which integrates the
    # damping implicitly) are first-order; at 1 ms they miss the ODE by ~1e-3 rad here.
    # Lower bound 1e-6: four orders of magnitude above RK4's error, far below the measured one.
    assert max_error_against_ode("implicitfast") > 1e-6


def test_actuator_fault_enters_exactly_like_the_input():
    a, b = FlexibleJointPlant(), FlexibleJointPlant()
    a.reset(0.2, -0.1, 0.5, 0.0)
    b.reset(0.2, -0.1, 0.5, 0.0)
    for k in range(200):
        u, fa = sample_input(k), (0.3 if k > 50 else 0.0)
        a.set_input(u, fa)
        b.set_input(u + fa, 0.0)
        assert a.data.ctrl[a.model.actuator("motor").id] == u + fa
        # Same ctrl to the last bit, so the trajectories must be bitwise identical.
        np.testing.assert_array_equal(a.descriptor_state(), b.descriptor_state())
        a.advance(STEPS_PER_SAMPLE)
        b.advance(STEPS_PER_SAMPLE)
    np.testing.assert_array_equal(a.qpos(), b.qpos())
    assert a.u == pytest.approx(sample_input(199)) and a.actuator_fault == 0.3


def test_accelerations_agree_with_the_ode_right_hand_side():
    plant = FlexibleJointPlant()
    rng = np.random.default_rng(7)
    for _ in range(50):
        x = rng.uniform([-3, -3, -10, -10], [3, 3, 10, 10])
        u, fa = rng.uniform(-5, 5), rng.uniform(-1, 1)
        plant.reset(*x)
        plant.set_input(u, fa)
        expected = ode(0.0, x, u + fa)[2:]
        # Same formula evaluated by MuJoCo (passive + actuator - bias forces, divided by
        # the diagonal mass matrix): agreement to rounding, a few ulps of ~1e3 rad/s^2.
        np.testing.assert_allclose(plant.accelerations(), expected, rtol=1e-12, atol=1e-10)
        z = plant.descriptor_state()
        np.testing.assert_allclose(z[:4], x, rtol=0, atol=0)
        np.testing.assert_allclose(z[4:], expected, rtol=1e-12, atol=1e-10)


def test_descriptor_state_belongs_to_the_current_input():
    plant = FlexibleJointPlant()
    plant.reset(0.1, 0.0)
    plant.set_input(0.0)
    plant.advance(5)
    am0 = plant.descriptor_state()[4]
    plant.set_input(1.0)  # no integration in between: only the acceleration changes
    am1 = plant.descriptor_state()[4]
    # d(am)/du = K_tau / J_m; rounding of ~1e2 rad/s^2 values only.
    assert am1 - am0 == pytest.approx(K_TAU / J_M, rel=1e-12)


def test_reading_does_not_change_the_trajectory():
    a, b = FlexibleJointPlant(), FlexibleJointPlant()
    for plant in (a, b):
        plant.reset(0.3, -0.2)
    for k in range(100):
        for plant in (a, b):
            plant.set_input(sample_input(k))
        a.descriptor_state()
        a.sensor("spring_deflection")
        a.advance(STEPS_PER_SAMPLE)
        b.advance(STEPS_PER_SAMPLE)
    # mj_forward between steps only recomputes derived quantities; bitwise equal states.
    np.testing.assert_array_equal(a.qpos(), b.qpos())
    np.testing.assert_array_equal(a.data.qvel, b.data.qvel)


def test_sensors_agree_with_accessors_after_a_step():
    plant = FlexibleJointPlant()
    plant.reset(0.4, -0.3, 1.0, -2.0)
    plant.set_input(2.0)
    plant.advance(7)
    # MuJoCo fact: right after mj_step, sensordata still belongs to the state before the
    # step; the plant must not return it.
    raw = plant.data.sensordata[plant.model.sensor("motor_angle").adr[0]]
    assert raw != plant.motor_angle()
    # jointpos/jointvel sensors copy qpos/qvel: exact equality.
    assert plant.sensor("motor_angle") == plant.motor_angle()
    assert plant.sensor("link_angle") == plant.link_angle()
    assert plant.sensor("motor_velocity") == plant.motor_velocity()
    assert plant.sensor("link_velocity") == plant.link_velocity()
    # Tendon length = 1 * thm + (-1) * thl: one subtraction, exact to 1 ulp.
    assert plant.spring_deflection() == pytest.approx(
        plant.motor_angle() - plant.link_angle(), rel=1e-15, abs=1e-16)
    with pytest.raises(ValueError, match="no_such_sensor"):
        plant.sensor("no_such_sensor")


def _shifted_model_file(tmp_path: Path) -> Path:
    """The robot with an unrelated joint, sensor and actuator declared first.

    Every raw index of the robot's elements moves (qpos, dof, ctrl and sensor addresses),
    so a plant that read by index instead of by name would read the wrong entries.
    """
    text = DEFAULT_MJCF.read_text()
    text = text.replace(
        "<worldbody>",
        '<worldbody>\n    <body name="decoy" pos="1 0 1">\n'
        '      <joint name="decoy" type="hinge" axis="1 0 0" damping="0.1"/>\n'
        '      <geom name="decoy" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2" '
        'contype="0" conaffinity="0" mass="0.1"/>\n    </body>',
        1,
    )
    text = text.replace("<sensor>", '<sensor>\n    <jointpos name="decoy" joint="decoy"/>', 1)
    text = text.replace("<actuator>",
                        '<actuator>\n    <motor name="decoy" joint="decoy" gear="1"/>', 1)
    text = text.replace('qpos="0 0" qvel="0 0" ctrl="0"', 'qpos="0 0 0" qvel="0 0 0" ctrl="0 0"')
    path = tmp_path / "shifted.xml"
    path.write_text(text)
    return path


def test_reads_by_name_not_by_index(tmp_path):
    shifted = FlexibleJointPlant(_shifted_model_file(tmp_path))
    plain = FlexibleJointPlant()
    assert shifted.model.jnt_qposadr[shifted.model.joint("motor").id] != 0
    for plant in (shifted, plain):
        plant.reset(0.1, -0.2, 0.3, -0.4)
    assert shifted.qpos()[shifted.model.joint("decoy").qposadr[0]] == 0.0
    assert (shifted.motor_angle(), shifted.link_angle()) == (0.1, -0.2)
    assert (shifted.motor_velocity(), shifted.link_velocity()) == (0.3, -0.4)
    for k in range(50):
        for plant in (shifted, plain):
            plant.set_input(sample_input(k), 0.1)
            plant.advance(STEPS_PER_SAMPLE)
    # The decoy is an independent body, so the robot's dynamics are unchanged; RK4 sums in
    # the same order per dof, but allow rounding-level differences (1e-12 rad).
    np.testing.assert_allclose(shifted.descriptor_state(), plain.descriptor_state(),
                               rtol=1e-12, atol=1e-12)
    assert shifted.sensor("link_angle") == shifted.link_angle()
    assert shifted.data.ctrl[shifted.model.actuator("decoy").id] == 0.0
    assert RobotParameters.from_mujoco(shifted.model) == RobotParameters.from_mujoco(plain.model)


def test_scene_file_drives_the_same_robot():
    scene, robot = FlexibleJointPlant(SCENE), FlexibleJointPlant()
    for plant in (scene, robot):
        plant.reset(0.2, 0.1)
        plant.set_input(1.0)
        plant.advance(100)
    # The scene only adds non-colliding scenery: identical physics, bitwise.
    np.testing.assert_array_equal(scene.descriptor_state(), robot.descriptor_state())


def test_overrides_and_bad_arguments():
    plant = FlexibleJointPlant(integrator="implicitfast", timestep=5e-4)
    assert plant.model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert plant.timestep == 5e-4
    assert FlexibleJointPlant(integrator="Euler").model.opt.integrator == (
        mujoco.mjtIntegrator.mjINT_EULER)
    assert FlexibleJointPlant().model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    with pytest.raises(BadInputError, match=r"^integrator: unknown integrator 'RK5'"):
        FlexibleJointPlant(integrator="RK5")
    with pytest.raises(BadInputError, match=r"^timestep: .*-0\.001"):
        FlexibleJointPlant(timestep=-0.001)
    with pytest.raises(FileNotFoundError):
        FlexibleJointPlant("/nonexistent/robot.xml")
    with pytest.raises(ValueError, match="finite"):
        plant.set_input(float("nan"))
    with pytest.raises(ValueError, match="n_steps"):
        plant.advance(-1)


def test_reset_and_time():
    plant = FlexibleJointPlant()
    plant.set_input(1.0)
    plant.advance(120)
    assert plant.time() == pytest.approx(0.12, abs=1e-12)  # 120 additions of 1e-3
    plant.reset(0.5, 0.25)
    assert plant.time() == 0.0 and plant.u == 0.0 and plant.actuator_fault == 0.0
    np.testing.assert_array_equal(plant.qpos(), [0.5, 0.25])
    q = plant.qpos()
    q[0] = 9.0  # a copy: the simulation is untouched
    assert plant.motor_angle() == 0.5


def test_warnings_are_reported(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends the warning to ./MUJOCO_LOG.TXT
    plant = FlexibleJointPlant()
    plant.set_input(3.0)
    plant.advance(1000)
    assert plant.check_warnings() == []
    plant.data.qpos[plant.model.joint("link").qposadr[0]] = np.nan
    plant.advance(1)  # MuJoCo detects the bad qpos, warns and resets the state
    warnings = plant.check_warnings()
    assert len(warnings) == 1 and "mjWARN_BADQPOS" in warnings[0]
    plant.reset()
    assert plant.check_warnings() == []


def test_a_blow_up_is_counted_and_writes_no_log_file(tmp_path, monkeypatch):
    """MuJoCo's default handler would append to MUJOCO_LOG.TXT in the working directory."""
    monkeypatch.chdir(tmp_path)
    plant = FlexibleJointPlant()
    plant.set_input(1e12)
    plant.advance(50)
    assert any("BADCTRL" in w or "BADQACC" in w for w in plant.check_warnings())
    assert list(tmp_path.iterdir()) == []
