"""The observer's robot model, derived from the compiled MJCF, against docs/method.md section 8."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
import scipy.linalg
from conftest_helpers import REFERENCE  # docs/method.md section 8
from scipy.integrate import solve_ivp

from observer.model import DescriptorTSModel
from testbed.errors import PlantModelError
from testbed.plant import DEFAULT_MJCF
from testbed.robot.elements import UnmodelledEffects, read_unmodelled_effects
from testbed.robot.parameters import (
    STATE_NAMES,
    STATE_UNITS,
    RobotParameters,
    check_model_form,
    read_robot_parameters,
)
from testbed.robot.premise import premise_from_estimate, sector_ok, sector_weights
from testbed.robot.ts_model import continuous_dynamics, robot_ts_model

T = 0.012


def model_of_file() -> mujoco.MjModel:
    """A fresh compiled model of the robot file (tests may change it)."""
    return mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF))


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return model_of_file()


@pytest.fixture(scope="module")
def params(model) -> RobotParameters:
    return RobotParameters.from_mujoco(model)


@pytest.fixture(scope="module")
def euler(params) -> DescriptorTSModel:
    return robot_ts_model(params, T)


@pytest.fixture(scope="module")
def zoh(params) -> DescriptorTSModel:
    return robot_ts_model(params, T, discretisation="zoh")


def decompose(model: DescriptorTSModel):
    """Eq. (7)-(9): M_i = -A22^-1 A21, Q_i = A11 + A12 M_i (computed here, independently)."""
    r = model.r
    out = []
    for a in model.A:
        m_i = -np.linalg.solve(a[r:, r:], a[r:, :r])
        out.append((m_i, a[:r, :r] + a[:r, r:] @ m_i))
    return out


def continuous_matrix(p: RobotParameters, rho: float) -> np.ndarray:
    """A_c on Z1 = [thm, thl, wm, wl] written out from the ODE of docs/method.md section 8."""
    return np.array([
        [0, 0, 1, 0],
        [0, 0, 0, 1],
        [-p.stiffness / p.motor_inertia, p.stiffness / p.motor_inertia,
         -p.damping / p.motor_inertia, 0],
        [p.stiffness / p.link_inertia, -(p.stiffness + rho * p.mgh) / p.link_inertia, 0,
         -p.link_damping / p.link_inertia],
    ])


# ----------------------------------------------------------------- parameters
def test_parameters_from_the_compiled_model(params):
    # The MJCF holds the values of docs/method.md; what the compiler and the parallel-axis sum
    # (J_l = I_com + m h^2, J_m = armature + 1e-8) do is a few float roundings (~1e-16
    # relative), so rel 1e-9 is generous yet would catch any wrong digit in the file.
    for key, value in REFERENCE.items():
        assert getattr(params, key) == pytest.approx(value, rel=1e-9, abs=1e-15), key


def test_inertias_match_mujoco_mass_matrix(model, params):
    data = mujoco.MjData(model)
    data.qpos[:] = [0.7, -1.1]  # sibling hinges on a fixed base: M does not depend on q
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    dm, dl = model.joint("motor").dofadr[0], model.joint("link").dofadr[0]
    # Rounding only (two different summation orders of the same few terms).
    assert full[dm, dm] == pytest.approx(params.motor_inertia, rel=1e-12)
    assert full[dl, dl] == pytest.approx(params.link_inertia, rel=1e-12)
    assert full[dm, dl] == 0.0


def test_seed_ratios(params):
    # The ratios the seed prints, 4 decimals (README.md step list).
    p = params
    assert round(T * p.stiffness / p.motor_inertia, 4) == 0.5838
    assert round(T * p.damping / p.motor_inertia, 4) == 0.1492
    assert round(T * p.stiffness / p.link_inertia, 4) == 0.2323
    assert round(T * (p.stiffness + p.mgh) / p.link_inertia, 4) == 0.6443
    assert round(T * p.gear / p.motor_inertia, 4) == 0.2595


def test_to_dict_round_trip(params):
    d = params.to_dict()
    assert set(d) == set(REFERENCE)
    assert RobotParameters(**d) == params


def test_link_damping_is_read_and_used(params):
    m = mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF))
    m.dof_damping[m.joint("link").dofadr[0]] = 0.01
    p = RobotParameters.from_mujoco(m)
    assert p.link_damping == 0.01 and p.damping == params.damping
    ts = robot_ts_model(p, T)
    # Row 6, column wl: T * (-B_l / J_l); exact up to one multiplication and division.
    np.testing.assert_allclose(ts.A[:, 5, 3], -T * 0.01 / p.link_inertia, rtol=1e-15)


def test_model_outside_the_class_is_refused():
    m = mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF))
    m.jnt_stiffness[m.joint("link").id] = 1.0
    with pytest.raises(PlantModelError, match=r"^joint 'link': has a joint spring"):
        RobotParameters.from_mujoco(m)


def test_link_as_child_of_rotor_is_refused(tmp_path):
    # A link nested in the rotor body would have a relative angle and a coupled mass matrix.
    text = DEFAULT_MJCF.read_text()
    text = text.replace("      </body>\n\n      <!-- Link:", "\n      <!-- Link:", 1)
    text = text.replace("    </body>\n  </worldbody>", "      </body>\n    </body>\n  </worldbody>")
    path = tmp_path / "nested.xml"
    path.write_text(text)
    nested = mujoco.MjModel.from_xml_path(str(path))
    assert nested.body_parentid[nested.body("link").id] == nested.body("rotor").id
    with pytest.raises(PlantModelError, match="mass matrix"):
        RobotParameters.from_mujoco(nested)


def test_lenient_reader_reads_a_plant_the_form_check_refuses(params):
    # A plant with friction, spring damping and a control range: the reader gives the
    # nominal parameters (none of those fields enters them), the effects come out
    # separately, and the strict check refuses it.
    m = mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF))
    m.dof_frictionloss[m.joint("link").dofadr[0]] = 0.02
    m.dof_frictionloss[m.joint("motor").dofadr[0]] = 0.01
    m.tendon_damping[m.tendon("spring").id] = 0.003
    m.actuator_ctrllimited[m.actuator("motor").id] = 1
    m.actuator_ctrlrange[m.actuator("motor").id] = (-2.0, 2.5)
    assert read_robot_parameters(m) == params
    effects = read_unmodelled_effects(m)
    assert effects == UnmodelledEffects(motor_frictionloss=0.01, link_frictionloss=0.02,
                                        spring_damping=0.003, ctrl_range=(-2.0, 2.5))
    assert not effects.none and read_unmodelled_effects(model_of_file()).none
    assert effects.to_dict() == {"motor_frictionloss": 0.01, "link_frictionloss": 0.02,
                                 "spring_damping": 0.003, "spring_frictionloss": 0.0,
                                 "ctrl_range": [-2.0, 2.5]}
    with pytest.raises(PlantModelError) as err:
        RobotParameters.from_mujoco(m)
    assert str(err.value) == ("joint 'motor': friction loss is not in the T-S model "
                              "(frictionloss = 0.01 N m)")


@pytest.mark.parametrize(("change", "message"), [
    (lambda m: m.dof_frictionloss.__setitem__(m.joint("link").dofadr[0], 0.1),
     "joint 'link': friction loss is not in the T-S model (frictionloss = 0.1 N m)"),
    (lambda m: m.tendon_damping.__setitem__(m.tendon("spring").id, 0.1),
     "tendon 'spring': damping or friction loss is not in the T-S model"),
    (lambda m: (m.actuator_ctrllimited.__setitem__(0, 1),
                m.actuator_ctrlrange.__setitem__(0, (-1.0, 1.0))),
     "actuator 'motor': a control range [-1.0, 1.0] (saturation) is not in the T-S model"),
    (lambda m: m.opt.gravity.__setitem__(slice(None), (0.0, -9.81, 0.0)),
     "joint 'link': the axis must be perpendicular to gravity"),
    (lambda m: (m.body_ipos.__setitem__(m.body("rotor").id, (0.0, 0.0, 0.01)),
                # the compiler marked the rotor's inertial frame as its body frame
                m.body_sameframe.__setitem__(m.body("rotor").id, 0)),
     "body 'rotor': the rotor's centre of mass must lie on the axis"),
    (lambda m: m.body_ipos.__setitem__(m.body("link").id, (0.0, 0.0, 0.155)),
     "body 'link': at qpos0 the centre of mass is above the axis"),
    (lambda m: m.tendon_lengthspring.__setitem__(m.tendon("spring").id, (0.1, 0.1)),
     "tendon 'spring': must have springlength 0"),
])
def test_form_check_names_the_element_first_and_takes_a_source(change, message):
    m = mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF))
    change(m)
    read_robot_parameters(m)  # the lenient reader never refuses a model with the names
    with pytest.raises(PlantModelError) as err:
        check_model_form(m)
    assert str(err.value).startswith(message)
    with pytest.raises(PlantModelError) as err:
        RobotParameters.from_mujoco(m, source="robot.xml")
    assert str(err.value).startswith(f"robot.xml: {message}")
    assert "\n" not in str(err.value)


def test_missing_element_is_named_by_reader_and_check():
    bare = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="motor"/><geom size="0.1"/></body>'
        "</worldbody></mujoco>")
    for call in (read_robot_parameters, read_unmodelled_effects, check_model_form):
        with pytest.raises(PlantModelError, match=r"^joint 'link': not in the MuJoCo model$"):
            call(bare)


# ------------------------------------------------------------- Euler matrices
def test_euler_matrices_equal_the_seed_printed_entries(euler):
    # Seed eq. (43), printed to 4 decimals: compare with atol 5e-5 (half a unit of the last
    # printed digit).  The seed's row 5 prints 0.5858 in column 2; the symmetry of the
    # spring term (k/J_m on thm and thl) requires 0.5838, a transcription slip (README).
    top = np.array([
        [1, 0, T, 0, 0, 0],
        [0, 1, 0, T, 0, 0],
        [0, 0, 1, 0, T, 0],
        [0, 0, 0, 1, 0, T],
    ])
    row5 = [-0.5838, 0.5838, -0.1492, 0, -0.012, 0]
    row6 = {0: [0.2323, -0.2323, 0, 0, 0, -0.012], 1: [0.2323, -0.6443, 0, 0, 0, -0.012]}
    for i in range(2):
        np.testing.assert_allclose(euler.A[i, :4], top, atol=1e-15)
        np.testing.assert_allclose(euler.A[i, 4], row5, atol=5e-5)
        np.testing.assert_allclose(euler.A[i, 5], row6[i], atol=5e-5)
        np.testing.assert_allclose(euler.B[i, :, 0], [0, 0, 0, 0, 0.2595, 0], atol=5e-5)
    np.testing.assert_array_equal(euler.Fa, euler.B)  # Fa = B
    np.testing.assert_array_equal(euler.E, np.diag([1, 1, 1, 1, 0, 0]))


def test_model_labels_and_output_matrices(euler):
    assert euler.q == 2 and euler.n == 6 and euler.r == 4
    assert euler.state_names == STATE_NAMES and len(STATE_UNITS) == 6
    assert euler.input_names == ("u",)
    assert euler.output_names == ("motor_angle", "link_angle", "motor_velocity")
    assert euler.fault_names == ("fa", "fs")
    assert euler.sample_time == T
    np.testing.assert_array_equal(euler.C[0], np.eye(6)[:3])
    np.testing.assert_array_equal(euler.Fs[0, :, 0], [0, 1, 0])  # seed: Fs = (0 1 0)'
    np.testing.assert_array_equal(euler.D, 0.0)
    np.testing.assert_array_equal(euler.Da, 0.0)


def test_output_and_fault_options(params):
    ts = robot_ts_model(params, outputs=("link_velocity", "motor_angle"),
                        sensor_fault_output="motor_angle", actuator_fault=False)
    np.testing.assert_array_equal(ts.C[0], np.eye(6)[[3, 0]])
    np.testing.assert_array_equal(ts.Fs[0, :, 0], [0, 1])
    assert ts.fault_names == ("fs",) and ts.n_a == 0
    ts = robot_ts_model(params, sensor_fault_output=None)
    assert ts.fault_names == ("fa",) and ts.n_s == 0
    for kwargs, word in [
        ({"outputs": ("motor_angle", "elbow")}, "elbow"),
        ({"sensor_fault_output": "link_velocity"}, "sensor_fault_output"),
        ({"discretisation": "tustin"}, "tustin"),
        ({"outputs": ("link_angle", "link_angle")}, "repeated"),
    ]:
        with pytest.raises(ValueError, match=word):
            robot_ts_model(params, **kwargs)
    with pytest.raises(ValueError, match="sample_time"):
        robot_ts_model(params, 0.0)


# ------------------------------------------------------------------ ZOH vs Euler
def test_zoh_q_is_the_matrix_exponential(params, zoh):
    for i, (m_i, q_i) in enumerate(decompose(zoh)):
        a_c = continuous_matrix(params, float(i))
        # expm evaluated twice the same way (scipy Pade), plus the trivial A12 = 0 sum.
        np.testing.assert_allclose(q_i, scipy.linalg.expm(a_c * T), rtol=1e-13, atol=1e-15)
        # Z2 = M Z1 + ...: the accelerations, as for Euler.
        np.testing.assert_allclose(m_i, a_c[2:], rtol=1e-13)
    np.testing.assert_array_equal(zoh.A[:, :4, 4:], 0.0)  # A12 = 0
    np.testing.assert_array_equal(zoh.A[:, 4:], robot_ts_model(params, T).A[:, 4:])


def test_zoh_step_is_exact_for_each_linear_rule(params, zoh):
    rng = np.random.default_rng(3)
    for i in range(2):
        a_c = continuous_matrix(params, float(i))
        b_c = np.array([0, 0, params.gear / params.motor_inertia, 0])
        for _ in range(5):
            x0, u = rng.uniform(-1, 1, 4), rng.uniform(-2, 2)
            ref = solve_ivp(lambda _t, x, a=a_c, b=b_c, u=u: a @ x + b * u, (0, T), x0,
                            method="DOP853", rtol=1e-12, atol=1e-14).y[:, -1]
            mu = np.eye(2)[i]
            _, z1_next = zoh.step(mu, np.r_[x0, 0, 0], np.array([u]))
            # Exact ZOH vs a 1e-12-tolerance ODE solve of the same linear system.
            np.testing.assert_allclose(z1_next, ref, rtol=1e-9, atol=1e-11)


def test_euler_and_zoh_agree_to_second_order(params):
    def gap(ts):
        return max(np.linalg.norm(qe - qz, 2) for (_, qe), (_, qz)
                   in zip(decompose(robot_ts_model(params, ts)),
                          decompose(robot_ts_model(params, ts, discretisation="zoh")),
                          strict=True))

    for i, (_, q_e) in enumerate(decompose(robot_ts_model(params, T))):
        a_c = continuous_matrix(params, float(i))
        # Euler: Q_i = I + T A_c exactly (rounding only).
        np.testing.assert_allclose(q_e, np.eye(4) + T * a_c, rtol=1e-14, atol=1e-16)
        # |expm(X) - I - X| <= exp|X| - 1 - |X|: a rigorous O(T^2) bound.
        x = T * np.linalg.norm(a_c, 2)
        q_z = scipy.linalg.expm(T * a_c)
        assert np.linalg.norm(q_z - q_e, 2) <= math.exp(x) - 1 - x
    # Halving T divides the gap by ~4 (second order); 3.5-4.5 allows the O(T^3) term.
    assert 3.5 < gap(T) / gap(T / 2) < 4.5


def _mujoco_continuous_jacobian(thl: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo's own linearisation at rest at ``thl``, as continuous ``(A_c, B_c)`` on Z1.

    ``mjd_transitionFD`` does not support RK4, so the model is stepped with MuJoCo's
    semi-implicit Euler with implicit damping off (``mjDSBL_EULERDAMP``): then one step of
    length ``h`` is ``v+ = v + h a(q, v, u)``, ``q+ = q + h v+`` exactly, so the velocity
    rows of the transition matrix are ``[0 I] + h [da/dq da/dv]`` and ``B = h da/du``: the
    continuous Jacobian comes out without any O(h) discretisation error.  MuJoCo's state
    ``[dq, v]`` is ordered by dof address; it is mapped to ``Z1 = [thm, thl, wm, wl]`` by
    the joints' names.
    """
    m = mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF))
    m.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_EULERDAMP
    data = mujoco.MjData(m)
    data.qpos[m.joint("link").qposadr[0]] = thl
    data.qpos[m.joint("motor").qposadr[0]] = thl  # spring relaxed
    mujoco.mj_forward(m, data)
    nx = 2 * m.nv + m.na
    a_fd, b_fd = np.zeros((nx, nx)), np.zeros((nx, m.nu))
    mujoco.mjd_transitionFD(m, data, 1e-6, True, a_fd, b_fd, None, None)
    dofs = [m.joint("motor").dofadr[0], m.joint("link").dofadr[0]]
    order = dofs + [m.nv + i for i in dofs]  # MuJoCo [dq, v] -> Z1
    a_d, b_d = a_fd[np.ix_(order, order)], b_fd[order, :]
    h = m.opt.timestep
    shift = np.hstack([np.zeros((2, 2)), np.eye(2)])  # [0 I]
    jac = (a_d[2:] - shift) / h  # [da/dq, da/dv]
    # The position rows confirm the semi-implicit form the mapping relies on:
    # q+ = q + h v+, i.e. [I, h I] + h^2 [da/dq, da/dv] (rounding of entries ~1e-3 only).
    np.testing.assert_allclose(a_d[:2], np.hstack([np.eye(2), h * np.eye(2)]) + h * h * jac,
                               rtol=0, atol=1e-15)
    a_c = np.vstack([shift, jac])
    b_c = np.vstack([np.zeros((2, 1)), b_d[2:] / h])
    return a_c, b_c


def test_zoh_rule_2_is_mujocos_own_linearisation_at_rest(zoh):
    # Rule 2 (rho = 1) is the Jacobian of sin at thl = 0, so there the ZOH model of rule 2
    # must be MuJoCo's linearisation discretised the same way: ZOH over T of the continuous
    # Jacobian, expm([[A_c, B_c], [0, 0]] T).  Rule 1 (rho = 0, no gravity stiffness) is
    # not, which shows that the comparison can fail.
    a_c, b_c = _mujoco_continuous_jacobian()
    aug = np.zeros((5, 5))
    aug[:4, :4], aug[:4, 4:] = a_c, b_c
    phi = scipy.linalg.expm(aug * T)
    # Centered differences with eps = 1e-6: truncation ~eps^2 |sin'''| / 6 ~ 2e-13 and
    # rounding ~1e-16 / eps relative on the h-scaled entries, divided by h = 1e-3: ~1e-10
    # on A_c, ~1e-12 after expm over T; 1e-9 leaves a margin yet is far below the rule gap.
    np.testing.assert_allclose(zoh.A[1, :4, :4], phi[:4, :4], rtol=0, atol=1e-9)
    np.testing.assert_allclose(zoh.B[1, :4], phi[:4, 4:], rtol=0, atol=1e-9)
    # The algebraic rows 5-6 hold the Jacobian itself (times T), in both discretisations.
    np.testing.assert_allclose(zoh.A[1, 4:, :4], T * a_c[2:], rtol=0, atol=1e-9)
    np.testing.assert_allclose(zoh.B[1, 4:], T * b_c[2:], rtol=0, atol=1e-9)
    assert np.abs(zoh.A[0, :4, :4] - phi[:4, :4]).max() > 1e-2


def test_zoh_rule_2_predicts_the_plant_for_small_deviations(zoh):
    # The simulated plant (RK4, 1 ms, 12 steps per sample, input held) from a small
    # deviation of rest: sin(x) - x ~ x^3/6 makes the plant differ from rule 2 by ~x^2/6
    # ~ 2e-7 relative at |x| = 1e-3 rad; RK4's error is ~1e-10 relative.  So the one-sample
    # prediction must agree to 1e-6 of the deviation, and rule 1's must not.
    from testbed.plant import FlexibleJointPlant

    plant = FlexibleJointPlant()
    rng = np.random.default_rng(5)
    for _ in range(5):
        x0, u = 1e-3 * rng.uniform(-1, 1, 4), 1e-3 * rng.uniform(-1, 1)
        plant.reset(*x0)
        plant.set_input(u)
        plant.advance(12)
        z1 = plant.descriptor_state()[:4]
        scale = np.abs(x0).max()
        pred = [zoh.step(np.eye(2)[i], np.r_[x0, 0, 0], np.array([u]))[1] for i in range(2)]
        np.testing.assert_allclose(pred[1], z1, rtol=0, atol=1e-6 * scale)
        assert np.abs(pred[0] - z1).max() > 1e-3 * scale


# ------------------------------------------------------------ sector and step
def test_one_step_with_sector_weights_is_an_euler_step_of_the_ode(params, euler):
    rng = np.random.default_rng(11)
    for _ in range(100):
        x = rng.uniform([-3, -np.pi, -5, -5], [3, np.pi, 5, 5])
        u, fa = rng.uniform(-3, 3), rng.uniform(-1, 1)
        mu = sector_weights(x[1])
        zc, z1_next = euler.step(mu, np.r_[x, 0, 0], np.array([u]), fa=np.array([fa]))
        f = continuous_dynamics(params, x, u, fa)
        # mu_1*0 + mu_2*1 = sin(thl)/thl, so the blended model has the exact sin: the two
        # agree to rounding (terms up to ~1e2 rad/s^2 times T).
        np.testing.assert_allclose(zc[4:], f[2:], rtol=1e-11, atol=1e-11)
        np.testing.assert_allclose(z1_next, x + T * f, rtol=1e-12, atol=1e-12)


def test_continuous_dynamics_matches_method_md(params):
    x = np.array([0.3, -0.4, 1.2, -0.7])
    u, fa = 0.9, 0.1
    r = REFERENCE
    am = (-r["stiffness"] * 0.7 - r["damping"] * 1.2 + r["gear"] * 1.0) / r["motor_inertia"]
    al = (r["stiffness"] * 0.7 - r["mass"] * r["gravity"] * r["com_distance"]
          * math.sin(-0.4)) / r["link_inertia"]
    # Parameters agree to ~1e-16, so the right-hand sides agree to rounding.
    np.testing.assert_allclose(continuous_dynamics(params, x, u, fa), [1.2, -0.7, am, al],
                               rtol=1e-12)
    batch = continuous_dynamics(params, np.tile(x, (3, 2, 1)), u, fa)
    assert batch.shape == (3, 2, 4)


def test_sector_weights_are_convex_in_the_sector():
    x = np.linspace(-np.pi, np.pi, 20001)
    mu = sector_weights(x)
    assert mu.shape == (x.size, 2)
    # mu_1 = 1 - mu_2 in floating point: the sum is 1 to one rounding.
    np.testing.assert_allclose(mu.sum(axis=-1), 1.0, rtol=0, atol=1e-15)
    assert np.all(mu >= 0.0) and np.all(mu <= 1.0)
    assert sector_weights(0.0).tolist() == [0.0, 1.0]
    # (mu_1 rho_1 + mu_2 rho_2) x = sin(x), rho = (0, 1); sinc vs sin: a few ulps.
    np.testing.assert_allclose(mu[:, 1] * x, np.sin(x), rtol=0, atol=1e-15)
    assert sector_weights(np.zeros((3, 4))).shape == (3, 4, 2)


def test_premise_and_sector_check():
    x1 = np.array([[0.1, 0.7, 0.0, 0.0, 0.3, -0.2], [0.0, -2.0, 1.0, 1.0, 0.0, 0.0]])
    np.testing.assert_array_equal(premise_from_estimate(x1, 0.5), sector_weights([0.7, -2.0]))
    assert sector_ok(np.array([0.0, np.pi, -np.pi]))
    assert not sector_ok(np.array([0.0, 3.2]))
    assert not sector_ok(np.nan)


def test_premise_mismatch_lipschitz_bounds_the_mismatch():
    """|Delta| <= ell |gamma1| for random states in the region and random estimates.

    Delta = sum_i (mu_i(est) - mu_i(true)) Qt_i X1 is the mismatch of eq. (27) for the
    robot (Rt, Tt, U are common to both rules); the bound must hold, and be reasonably
    tight (within a factor 3 of the worst sample seen), or it certifies too little.
    """
    from observer import augmented_model
    from testbed.robot.premise import (
        SINC_LIPSCHITZ,
        premise_from_estimate,
        premise_mismatch_lipschitz,
    )

    mj = mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF))
    aug = augmented_model(robot_ts_model(RobotParameters.from_mujoco(mj)))
    bound = 1.0
    ell = premise_mismatch_lipschitz(aug, bound)
    assert 0.4361 < SINC_LIPSCHITZ < 0.4363  # max |d/dx sin(x)/x|, at x ~ 2.08
    rng = np.random.default_rng(0)
    ratios = []
    for _ in range(2000):
        x1 = rng.normal(size=aug.n1)
        x1[1] = rng.uniform(-bound, bound)
        gamma = rng.normal(size=aug.n1) * rng.choice([1e-3, 0.1, 1.0, 3.0])
        mu_true = premise_from_estimate(x1)
        mu_est = premise_from_estimate(x1 + gamma)
        delta = np.tensordot(mu_est - mu_true, aug.Qt, 1) @ x1
        ratios.append(np.linalg.norm(delta) / np.linalg.norm(gamma))
    assert max(ratios) <= ell * (1 + 1e-9)
    assert max(ratios) > ell / 3
    with pytest.raises(ValueError, match="euler"):
        zoh = augmented_model(robot_ts_model(RobotParameters.from_mujoco(mj),
                                             discretisation="zoh"))
        premise_mismatch_lipschitz(zoh, bound)


def test_from_mjcf_names_the_file(tmp_path):
    assert RobotParameters.from_mjcf(DEFAULT_MJCF) == RobotParameters.from_mujoco(model_of_file())
    text = DEFAULT_MJCF.read_text().replace('<joint name="link"/>',
                                            '<joint name="link" frictionloss="0.1"/>')
    assert 'frictionloss="0.1"' in text
    path = tmp_path / "friction.xml"
    path.write_text(text)
    with pytest.raises(PlantModelError) as err:
        RobotParameters.from_mjcf(path)
    assert str(err.value) == (f"{path}: joint 'link': friction loss is not in the T-S model "
                              "(frictionloss = 0.1 N m)")
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody>")
    with pytest.raises(PlantModelError, match=f"^{broken}: ") as err:
        RobotParameters.from_mjcf(broken)
    assert "\n" not in str(err.value)


def test_the_premise_of_one_estimate_is_the_batched_premise_bit_for_bit():
    """premise_from_estimate has a scalar path for the observer step (1-D input) and
    np.sinc for a batch: the same numbers, including thl = 0, the sector's ends and past."""
    rng = np.random.default_rng(3)
    thl = np.concatenate([rng.normal(0.0, 1.0, 5000), rng.normal(0.0, 1e-9, 200),
                          [0.0, -0.0, np.pi, -np.pi, 4.0, 1e-300]])
    x1 = np.zeros((thl.size, 6))
    x1[:, 1] = thl
    batch = premise_from_estimate(x1)
    one = np.array([premise_from_estimate(row) for row in x1])
    np.testing.assert_array_equal(one, batch)
