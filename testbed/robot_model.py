"""The flexible joint robot as a discrete-time T-S descriptor model (docs/method.md section 8).

Everything here is derived from a compiled MuJoCo model, read by the names of its elements
(joints ``motor`` and ``link``, tendon ``spring``, actuator ``motor``), in three separate
pieces:

* :func:`read_robot_parameters`: the physical parameters (inertias, spring, damping, gear,
  mass, centre-of-mass distance, gravity) of *any* model with those elements, a perturbed
  plant with friction or saturation included;
* :func:`read_unmodelled_effects`: what such a plant has that the T-S model does not
  (friction losses, spring damping, a control range);
* :func:`check_model_form`: the strict check that a model is of the form the ODE below
  assumes, which the observer's nominal model must pass.

:meth:`RobotParameters.from_mujoco` is the check followed by the reader, so the observer's
model and the simulated plant share one source of truth.

The continuous-time model (docs/method.md section 8, the robot of the paper's section 4) is

.. math::

    J_m \\ddot\\theta_m = -k(\\theta_m - \\theta_l) - B_v \\dot\\theta_m + K_\\tau (u + f_a)

    J_l \\ddot\\theta_l = k(\\theta_m - \\theta_l) - B_l \\dot\\theta_l - m g h \\sin\\theta_l

(``B_l = 0`` in the reference robot).  With ``z = [thm, thl, wm, wl, am, al]`` the paper's
eq. (43) is its Euler discretisation at ``T = 0.012 s`` written as a singular model with
``r = 4`` differential and 2 algebraic variables, and ``sin(thl)`` handled by the sector
nonlinearity ``sin(x) = rho(x) x``, ``rho(x) = sin(x)/x`` in ``[0, 1]`` for ``|x| <= pi``
(two rules: ``rho = 0`` and ``rho = 1``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco
import numpy as np
import scipy.linalg

from observer.model import DescriptorTSModel
from testbed.errors import PlantModelError

__all__ = [
    "STATE_NAMES",
    "STATE_UNITS",
    "HingeGeometry",
    "RobotElements",
    "RobotParameters",
    "UnmodelledEffects",
    "check_model_form",
    "continuous_dynamics",
    "element_id",
    "premise_from_estimate",
    "read_robot_parameters",
    "read_unmodelled_effects",
    "robot_ts_model",
    "sector_ok",
    "sector_weights",
]

#: Descriptor state ``z`` of eq. (43): four differential, then two algebraic variables.
STATE_NAMES = (
    "motor_angle",
    "link_angle",
    "motor_velocity",
    "link_velocity",
    "motor_acceleration",
    "link_acceleration",
)
STATE_UNITS = ("rad", "rad", "rad/s", "rad/s", "rad/s^2", "rad/s^2")

#: Rule values of the sector variable ``rho = sin(thl)/thl``: rule 1 ``rho = 0``,
#: rule 2 ``rho = 1``.
RHO = (0.0, 1.0)

_DISCRETISATIONS = ("euler", "zoh")

#: Relative tolerance for the form checks of :func:`check_model_form` (values read back
#: from a compiled model agree with each other to rounding, ~1e-16).
_STRUCT_RTOL = 1e-9


def element_id(model: mujoco.MjModel, obj: mujoco.mjtObj, name: str, kind: str) -> int:
    """Id of the element ``name`` of type ``obj``; ``kind`` names the type in the message.

    Raises
    ------
    testbed.errors.PlantModelError
        No such element: ``"<kind> '<name>': not in the MuJoCo model"``.
    """
    idx = mujoco.mj_name2id(model, obj, name)
    if idx < 0:
        raise PlantModelError(f"{kind} {name!r}: not in the MuJoCo model")
    return idx


@dataclass(frozen=True)
class RobotElements:
    """Ids of the robot's named elements in one compiled model.

    Joints ``motor`` and ``link``, fixed tendon ``spring``, actuator ``motor``
    (:meth:`find` resolves them by name, never by raw index).
    """

    motor_joint: int
    link_joint: int
    spring: int
    actuator: int

    @classmethod
    def find(cls, model: mujoco.MjModel) -> RobotElements:
        """Resolve the names; a missing one is a :class:`~testbed.errors.PlantModelError`."""
        return cls(
            motor_joint=element_id(model, mujoco.mjtObj.mjOBJ_JOINT, "motor", "joint"),
            link_joint=element_id(model, mujoco.mjtObj.mjOBJ_JOINT, "link", "joint"),
            spring=element_id(model, mujoco.mjtObj.mjOBJ_TENDON, "spring", "tendon"),
            actuator=element_id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, "motor", "actuator"),
        )

    def dof(self, model: mujoco.MjModel, joint: str) -> int:
        """Dof address of joint ``"motor"`` or ``"link"``."""
        joint_id = self.motor_joint if joint == "motor" else self.link_joint
        return int(model.jnt_dofadr[joint_id])


@dataclass(frozen=True)
class HingeGeometry:
    """A hinge joint's body at ``qpos0``, in world coordinates.

    Attributes
    ----------
    axis : ndarray, shape (3,)
        Unit joint axis.
    anchor : ndarray, shape (3,)
        Joint anchor.
    com_offset : ndarray, shape (3,)
        ``d``, from the anchor to the body's centre of mass.
    inertia_com_axis : float
        The body's inertia about the axis through its centre of mass parallel to the joint
        axis (parallel-axis theorem: ``J_axis = inertia_com_axis + m h^2``).
    com_distance : float
        ``h = |axis x d|``, the distance of the centre of mass from the axis.
    mass : float
        The body's mass.
    """

    axis: np.ndarray
    anchor: np.ndarray
    com_offset: np.ndarray
    inertia_com_axis: float
    com_distance: float
    mass: float

    @classmethod
    def at_qpos0(cls, model: mujoco.MjModel, data: mujoco.MjData, joint_id: int) -> HingeGeometry:
        """Read it from ``data`` after ``mj_kinematics`` at ``qpos0``."""
        body = model.jnt_bodyid[joint_id]
        axis = np.array(data.xaxis[joint_id], dtype=float)
        axis /= np.linalg.norm(axis)
        rot = np.array(data.ximat[body], dtype=float).reshape(3, 3)  # inertia frame -> world
        inertia = np.diag(np.asarray(model.body_inertia[body], dtype=float))
        anchor = np.array(data.xanchor[joint_id], dtype=float)
        d = np.array(data.xipos[body], dtype=float) - anchor
        return cls(
            axis=axis,
            anchor=anchor,
            com_offset=d,
            inertia_com_axis=float(axis @ rot @ inertia @ rot.T @ axis),
            com_distance=float(np.linalg.norm(np.cross(axis, d))),
            mass=float(model.body_mass[body]),
        )


def _hinge_geometries(model: mujoco.MjModel, ids: RobotElements
                      ) -> tuple[HingeGeometry, HingeGeometry]:
    """The motor's and the link's :class:`HingeGeometry` at ``qpos0``."""
    data = mujoco.MjData(model)  # qpos = qpos0
    mujoco.mj_kinematics(model, data)
    return (HingeGeometry.at_qpos0(model, data, ids.motor_joint),
            HingeGeometry.at_qpos0(model, data, ids.link_joint))


def _spring_coefficients(model: mujoco.MjModel, ids: RobotElements) -> dict[int, float]:
    """Joint id -> coefficient of the joint wraps of tendon ``spring`` (length ``sum c q``)."""
    adr, num = int(model.tendon_adr[ids.spring]), int(model.tendon_num[ids.spring])
    coef: dict[int, float] = {}
    for w in range(adr, adr + num):
        if model.wrap_type[w] == mujoco.mjtWrap.mjWRAP_JOINT:
            joint = int(model.wrap_objid[w])
            coef[joint] = coef.get(joint, 0.0) + float(model.wrap_prm[w])
    return coef


@dataclass(frozen=True)
class RobotParameters:
    """Physical parameters of the single-link flexible joint robot (docs/method.md section 8).

    Attributes
    ----------
    motor_inertia : float
        ``J_m`` in kg m^2: the motor joint's armature plus the rotor body's inertia about
        the axis.
    link_inertia : float
        ``J_l`` in kg m^2 about the joint axis: the link body's inertia about the parallel
        axis through its centre of mass, plus ``m h^2``, plus the link joint's armature.
    stiffness : float
        ``k`` in N m/rad (stiffness of the fixed tendon ``spring``).
    damping : float
        ``B_v`` in N m s/rad (damping of the motor dof).
    gear : float
        ``K_tau`` in N m/V (actuator gear times its fixed gain).
    mass : float
        ``m`` in kg, mass of the link body.
    com_distance : float
        ``h`` in m, distance of the link's centre of mass from the axis.
    gravity : float
        ``g`` in m/s^2.
    link_damping : float
        ``B_l`` in N m s/rad, damping of the link dof (0 in the reference robot); it enters
        the link equation as ``-B_l thl'``.
    """

    motor_inertia: float
    link_inertia: float
    stiffness: float
    damping: float
    gear: float
    mass: float
    com_distance: float
    gravity: float
    link_damping: float = 0.0

    @property
    def mgh(self) -> float:
        """Gravity torque amplitude ``m g h`` in N m."""
        return self.mass * self.gravity * self.com_distance

    @classmethod
    def from_mujoco(cls, model: mujoco.MjModel, *, source: object = None) -> RobotParameters:
        """The observer's nominal parameters: :func:`check_model_form`, then the reader.

        Parameters
        ----------
        model : mujoco.MjModel
            A compiled model, e.g. of ``mjcf/flexible_joint_robot.xml``.
        source : str or Path, optional
            Where the model came from (the MJCF path); prefixes the error message.

        Returns
        -------
        RobotParameters
            As :func:`read_robot_parameters`.

        Raises
        ------
        testbed.errors.PlantModelError
            A named element is missing or the model is not of the form of the ODE of
            docs/method.md section 8 (one line, see :func:`check_model_form`).
        """
        check_model_form(model, source=source)
        return read_robot_parameters(model)

    @classmethod
    def from_mjcf(cls, path: str | Path) -> RobotParameters:
        """Compile an MJCF file and read the observer's nominal parameters from it.

        :meth:`from_mujoco` on a freshly compiled model, with the file as the message's
        source: e.g. ``robot.xml: joint 'link': friction loss is not in the T-S model ...``.

        Raises
        ------
        testbed.errors.PlantModelError
            MuJoCo cannot compile the file (its message, one line), or the model is refused.
        """
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:  # MuJoCo's parser and compiler errors
            detail = " ".join(str(exc).split())
            raise PlantModelError(f"{path}: {detail}") from None
        return cls.from_mujoco(model, source=path)

    def to_dict(self) -> dict:
        """Parameters as a plain ``dict`` of floats (JSON-serialisable)."""
        return {key: float(value) for key, value in asdict(self).items()}


def read_robot_parameters(model: mujoco.MjModel) -> RobotParameters:
    """Read the physical parameters of any compiled model with the robot's named elements.

    Lenient: nothing about the model's form is checked beyond the names (joints ``motor``
    and ``link``, tendon ``spring``, actuator ``motor``), so a plant with friction, link
    damping, spring damping or a control range is read as well (its extra effects are
    :func:`read_unmodelled_effects`).  ``J_m`` is the motor armature plus the rotor's inertia
    about the axis, ``J_l = I_com,axis + m h^2 +`` link armature (at ``qpos0``), ``k`` the tendon
    stiffness times ``c^2`` (``c`` the motor joint's tendon coefficient), ``K_tau`` gear times
    fixed gain, ``B_v`` and ``B_l`` the dof dampings, ``g = |gravity|``.

    Raises
    ------
    testbed.errors.PlantModelError
        A named element is missing.
    """
    ids = RobotElements.find(model)
    motor, link = _hinge_geometries(model, ids)
    dof_m, dof_l = ids.dof(model, "motor"), ids.dof(model, "link")
    c_m = _spring_coefficients(model, ids).get(ids.motor_joint, 0.0)
    h = link.com_distance
    act = ids.actuator
    return RobotParameters(
        motor_inertia=(float(model.dof_armature[dof_m]) + motor.inertia_com_axis
                       + motor.mass * motor.com_distance**2),  # + 0.0 for a rotor on the axis
        link_inertia=link.inertia_com_axis + link.mass * h * h + float(model.dof_armature[dof_l]),
        stiffness=float(model.tendon_stiffness[ids.spring]) * c_m * c_m,
        damping=float(model.dof_damping[dof_m]),
        gear=float(model.actuator_gear[act, 0] * model.actuator_gainprm[act, 0]),
        mass=link.mass,
        com_distance=h,
        gravity=float(np.linalg.norm(np.asarray(model.opt.gravity, dtype=float))),
        link_damping=float(model.dof_damping[dof_l]),
    )


@dataclass(frozen=True)
class UnmodelledEffects:
    """What a compiled plant simulates that the T-S model of eq. (43) does not have.

    Attributes
    ----------
    motor_frictionloss, link_frictionloss : float
        Coulomb friction (MuJoCo ``frictionloss``, N m) of the motor and the link dof.
    spring_damping : float
        Damping of the tendon ``spring`` on the deflection ``thm - thl`` (N m s/rad:
        the tendon damping times ``c^2``).
    spring_frictionloss : float
        Friction loss of the tendon ``spring`` (N m: the tendon's times ``|c|``).
    ctrl_range : tuple of float or None
        ``(low, high)`` of the actuator ``motor`` when its control is limited (V; the
        plant then clips ``u + fa``), else ``None``.
    """

    motor_frictionloss: float = 0.0
    link_frictionloss: float = 0.0
    spring_damping: float = 0.0
    spring_frictionloss: float = 0.0
    ctrl_range: tuple[float, float] | None = None

    @property
    def none(self) -> bool:
        """No unmodelled effect at all."""
        return self == UnmodelledEffects()

    def to_dict(self) -> dict:
        """Plain ``dict`` (JSON-serialisable; ``ctrl_range`` a list or ``None``)."""
        out = {key: float(value) for key, value in asdict(self).items() if key != "ctrl_range"}
        out["ctrl_range"] = None if self.ctrl_range is None else [float(v) for v in self.ctrl_range]
        return out


def read_unmodelled_effects(model: mujoco.MjModel) -> UnmodelledEffects:
    """The :class:`UnmodelledEffects` of a compiled model with the robot's named elements.

    Raises
    ------
    testbed.errors.PlantModelError
        A named element is missing.
    """
    ids = RobotElements.find(model)
    c_m = _spring_coefficients(model, ids).get(ids.motor_joint, 0.0)
    act = ids.actuator
    limited = bool(model.actuator_ctrllimited[act])
    return UnmodelledEffects(
        motor_frictionloss=float(model.dof_frictionloss[ids.dof(model, "motor")]),
        link_frictionloss=float(model.dof_frictionloss[ids.dof(model, "link")]),
        spring_damping=float(model.tendon_damping[ids.spring]) * c_m * c_m,
        spring_frictionloss=float(model.tendon_frictionloss[ids.spring]) * abs(c_m),
        ctrl_range=(tuple(float(v) for v in model.actuator_ctrlrange[act]) if limited
                    else None),
    )


def check_model_form(model: mujoco.MjModel, *, source: object = None) -> None:
    """Check that a compiled model is of the form the T-S model assumes (docs/method.md section 8).

    The observer's nominal model must pass this; a plant need not.  Checked: both joints
    hinges without joint springs or nonlinear damping, no unmodelled effect
    (:func:`read_unmodelled_effects`: friction, spring damping, a control range); one axis
    for both joints, perpendicular to gravity, the link's centre of mass hanging below it
    at ``qpos0`` and the rotor's on it; a linear spring ``k (thm - thl)``; a plain motor
    actuator on joint ``motor``; MuJoCo's joint-space mass matrix (``mj_fullM``) equal to
    ``diag(J_m, J_l)``.

    Parameters
    ----------
    model : mujoco.MjModel
    source : str or Path, optional
        Where the model came from; when given the message reads ``"<source>: <element>: ..."``.

    Raises
    ------
    testbed.errors.PlantModelError
        The first failed check, one line starting with the element, e.g.
        ``joint 'link': friction loss is not in the T-S model (frictionloss = 0.1 N m)``.
    """
    try:
        ids = RobotElements.find(model)
        _check_joints(model, ids)
        _refuse_unmodelled(read_unmodelled_effects(model))
        _check_geometry(model, ids, *_hinge_geometries(model, ids))
        _check_spring(model, ids)
        _check_actuator(model, ids)
        _check_mass_matrix(model, ids, read_robot_parameters(model))
    except PlantModelError as exc:
        if source is None:
            raise
        raise PlantModelError(f"{source}: {exc}") from None


def _check_joints(model: mujoco.MjModel, ids: RobotElements) -> None:
    for name, j in (("motor", ids.motor_joint), ("link", ids.link_joint)):
        if model.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
            raise PlantModelError(f"joint {name!r}: must be a hinge")
        if model.jnt_stiffness[j] != 0.0 or np.any(model.jnt_stiffnesspoly[j] != 0.0):
            raise PlantModelError(f"joint {name!r}: has a joint spring; the spring must be the "
                                  "tendon 'spring'")
        if np.any(model.dof_dampingpoly[model.jnt_dofadr[j]] != 0.0):
            raise PlantModelError(f"joint {name!r}: nonlinear damping is not in the T-S model")


def _refuse_unmodelled(effects: UnmodelledEffects) -> None:
    for name in ("motor", "link"):
        value = getattr(effects, f"{name}_frictionloss")
        if value != 0.0:
            raise PlantModelError(f"joint {name!r}: friction loss is not in the T-S model "
                                  f"(frictionloss = {value:g} N m)")
    if effects.spring_damping != 0.0 or effects.spring_frictionloss != 0.0:
        raise PlantModelError("tendon 'spring': damping or friction loss is not in the T-S "
                              "model (a plain linear spring is)")
    if effects.ctrl_range is not None:
        raise PlantModelError(f"actuator 'motor': a control range {list(effects.ctrl_range)} "
                              "(saturation) is not in the T-S model")


def _check_geometry(model: mujoco.MjModel, ids: RobotElements, motor: HingeGeometry,
                    link: HingeGeometry) -> None:
    """One axis, same sense; perpendicular to gravity; COM below it; the rotor's on it."""
    # Same axis, same sense: then thm - thl is the spring's deflection.
    if motor.axis @ link.axis < 1.0 - _STRUCT_RTOL or np.linalg.norm(
        np.cross(link.axis, motor.anchor - link.anchor)
    ) > 1e-12:
        raise PlantModelError("joint 'link': must share joint 'motor''s axis, in the same sense")
    gvec = np.asarray(model.opt.gravity, dtype=float)
    g = float(np.linalg.norm(gvec))
    if g == 0.0:
        return
    h, d = link.com_distance, link.com_offset
    link_body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY,
                                  model.jnt_bodyid[ids.link_joint])
    if abs(link.axis @ gvec) > _STRUCT_RTOL * g:
        raise PlantModelError("joint 'link': the axis must be perpendicular to gravity")
    if h > 0.0 and np.linalg.norm(np.cross(d, gvec)) > 1e-9 * g * max(h, 1.0):
        raise PlantModelError(f"body {link_body!r}: at qpos0 the centre of mass must hang "
                              "straight below the axis (torque -m g h sin(thl))")
    if h > 0.0 and d @ gvec < 0.0:
        raise PlantModelError(f"body {link_body!r}: at qpos0 the centre of mass is above the "
                              "axis")
    if motor.mass > 0.0 and motor.com_distance > 1e-12:
        rotor_body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY,
                                       model.jnt_bodyid[ids.motor_joint])
        raise PlantModelError(f"body {rotor_body!r}: the rotor's centre of mass must lie on "
                              "the axis (no gravity torque on the motor)")


def _check_spring(model: mujoco.MjModel, ids: RobotElements) -> None:
    """Fixed tendon ``L = c (thm - thl)``, rest length 0, no polynomial terms or armature."""
    ten = ids.spring
    adr, num = int(model.tendon_adr[ten]), int(model.tendon_num[ten])
    if any(model.wrap_type[w] != mujoco.mjtWrap.mjWRAP_JOINT for w in range(adr, adr + num)):
        raise PlantModelError("tendon 'spring': must be a fixed (joint) tendon")
    coef = _spring_coefficients(model, ids)
    c_m, c_l = coef.get(ids.motor_joint, 0.0), coef.get(ids.link_joint, 0.0)
    if set(coef) != {ids.motor_joint, ids.link_joint} or c_m == 0.0 or c_m != -c_l:
        raise PlantModelError("tendon 'spring': must couple exactly joints 'motor' and 'link' "
                              "with opposite coefficients (length c (thm - thl))")
    if np.any(model.tendon_lengthspring[ten] != 0.0):
        raise PlantModelError("tendon 'spring': must have springlength 0 (relaxed at thm = thl)")
    if (np.any(model.tendon_stiffnesspoly[ten] != 0.0)
            or np.any(model.tendon_dampingpoly[ten] != 0.0)
            or model.tendon_armature[ten] != 0.0):
        raise PlantModelError("tendon 'spring': must be a plain linear spring (no armature or "
                              "polynomial terms)")


def _check_actuator(model: mujoco.MjModel, ids: RobotElements) -> None:
    """Torque ``gear * gain * ctrl`` on joint ``motor``, nothing else."""
    act = ids.actuator
    if (model.actuator_trntype[act] != mujoco.mjtTrn.mjTRN_JOINT
            or model.actuator_trnid[act, 0] != ids.motor_joint):
        raise PlantModelError("actuator 'motor': must drive joint 'motor'")
    if (model.actuator_gaintype[act] != mujoco.mjtGain.mjGAIN_FIXED
            or model.actuator_biastype[act] != mujoco.mjtBias.mjBIAS_NONE
            or model.actuator_dyntype[act] != mujoco.mjtDyn.mjDYN_NONE
            or model.actuator_damping[act] != 0.0
            or model.actuator_armature[act] != 0.0):
        raise PlantModelError("actuator 'motor': must be a plain <motor> (fixed gain, no bias, "
                              "no dynamics, damping or armature)")


def _check_mass_matrix(model: mujoco.MjModel, ids: RobotElements,
                       params: RobotParameters) -> None:
    """MuJoCo's own joint-space inertia must be ``diag(J_m, J_l)`` (independent bodies)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    dofs = [ids.dof(model, "motor"), ids.dof(model, "link")]
    sub = _full_mass_matrix(model, data)[np.ix_(dofs, dofs)]
    j_m, j_l = params.motor_inertia, params.link_inertia
    if (not math.isclose(sub[0, 0], j_m, rel_tol=_STRUCT_RTOL)
            or not math.isclose(sub[1, 1], j_l, rel_tol=_STRUCT_RTOL)
            or abs(sub[0, 1]) > _STRUCT_RTOL * max(j_m, j_l)):
        raise PlantModelError(
            "body 'link': the joint-space mass matrix is not diag(J_m, J_l): the link and the "
            f"rotor must be independent bodies (mj_fullM gives {sub.tolist()}, expected "
            f"diag({j_m}, {j_l}))"
        )


def _full_mass_matrix(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Dense joint-space inertia ``M(qpos)`` (after ``mj_forward``).

    MuJoCo 4 has ``mj_fullM(m, d, dst)`` (``MjData.qM`` is gone); MuJoCo 3 had
    ``mj_fullM(m, dst, d.qM)``.
    """
    full = np.zeros((model.nv, model.nv))
    if hasattr(data, "qM"):
        mujoco.mj_fullM(model, full, data.qM)
    else:
        mujoco.mj_fullM(model, data, full)
    return full


def continuous_dynamics(
    params: RobotParameters, state, u, fa=0.0
) -> np.ndarray:
    """Right-hand side of the robot's ODE (docs/method.md section 8).

    Parameters
    ----------
    params : RobotParameters
    state : array_like, shape (..., 4)
        ``[thm, thl, wm, wl]``.
    u, fa : float or array_like
        Input voltage and actuator fault (added before the gear).

    Returns
    -------
    ndarray, shape (..., 4)
        ``[wm, wl, am, al]`` with
        ``am = (-k (thm - thl) - B_v wm + K_tau (u + fa)) / J_m`` and
        ``al = (k (thm - thl) - B_l wl - m g h sin(thl)) / J_l``.
    """
    x = np.asarray(state, dtype=float)
    thm, thl, wm, wl = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    p = params
    spring = p.stiffness * (thm - thl)
    am = (-spring - p.damping * wm + p.gear * (np.asarray(u) + np.asarray(fa))) / p.motor_inertia
    al = (spring - p.link_damping * wl - p.mgh * np.sin(thl)) / p.link_inertia
    return np.stack(np.broadcast_arrays(wm, wl, am, al), axis=-1)


def _continuous_matrices(params: RobotParameters, rho: float) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``A_c`` (4x4) and ``B_c`` (4x1) on ``Z1 = [thm, thl, wm, wl]`` for one rule."""
    p = params
    a_c = np.array([
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [-p.stiffness / p.motor_inertia, p.stiffness / p.motor_inertia,
         -p.damping / p.motor_inertia, 0.0],
        [p.stiffness / p.link_inertia, -(p.stiffness + rho * p.mgh) / p.link_inertia,
         0.0, -p.link_damping / p.link_inertia],
    ])
    b_c = np.array([[0.0], [0.0], [p.gear / p.motor_inertia], [0.0]])
    return a_c, b_c


def robot_ts_model(
    params: RobotParameters,
    sample_time: float = 0.012,
    *,
    outputs: Sequence[str] = ("motor_angle", "link_angle", "motor_velocity"),
    sensor_fault_output: str | None = "link_angle",
    actuator_fault: bool = True,
    discretisation: str = "euler",
) -> DescriptorTSModel:
    """The robot as a two-rule discrete-time T-S singular model, eq. (43) of the paper.

    ``E = diag(I_4, 0_2)``.  With ``"euler"`` (the paper's discretisation) rule ``i``
    (``rho_1 = 0``, ``rho_2 = 1``) reads, for ``z = [thm, thl, wm, wl, am, al]``:

    * rows 1-4: ``z1+ = z1 + T z3``, ``z2+ = z2 + T z4``, ``z3+ = z3 + T z5``,
      ``z4+ = z4 + T z6``;
    * row 5: ``0 = T(-k/J_m z1 + k/J_m z2 - B_v/J_m z3 + K_tau/J_m u) - T z5``;
    * row 6: ``0 = T(k/J_l z1 - (k + rho_i m g h)/J_l z2 - B_l/J_l z4) - T z6``;

    ``B = Fa = [0, 0, 0, 0, T K_tau/J_m, 0]'`` (the actuator fault adds to ``u``).  So the
    algebraic rows make ``z5, z6`` the accelerations and ``A22 = -T I``.

    With ``"zoh"`` rows 1-4 are the exact zero-order-hold discretisation of each rule's
    continuous linear model on ``Z1 = [thm, thl, wm, wl]``: ``A11 = expm(A_c,i T)``,
    ``A12 = 0``, ``B1 = Fa1 = int_0^T expm(A_c,i s) ds B_c`` (from the exponential of the
    augmented matrix ``[[A_c, B_c], [0, 0]] T``); rows 5-6 are the same as for Euler.  Then
    ``Q_i = A11 + A12 M_i = expm(A_c,i T)`` (eq. 9).

    Parameters
    ----------
    params : RobotParameters
    sample_time : float
        ``T`` in seconds (0.012 in the paper).
    outputs : sequence of str
        State names (from :data:`STATE_NAMES`) measured, in order; ``C`` selects them.
        Default: motor angle, link angle, motor velocity (docs/method.md section 8).
    sensor_fault_output : str or None
        The output that carries the additive sensor fault ``fs`` (``Fs`` is its unit
        column); ``None`` for no sensor fault.  The seed: ``Fs = (0 1 0)'``.
    actuator_fault : bool
        Include the actuator fault ``fa`` with ``Fa = B``.
    discretisation : {"euler", "zoh"}

    Returns
    -------
    observer.DescriptorTSModel
        Two rules; ``D = Da = 0``; fault names ``("fa", "fs")`` (those present, actuator
        first); input name ``"u"``; ``sample_time = T``.

    Raises
    ------
    ValueError
        Unknown output name, repeated output, ``sensor_fault_output`` not among the
        outputs, unknown ``discretisation``, or a non-positive ``sample_time``.

    References
    ----------
    Eq. (1), (43) of the seed paper; docs/method.md section 8 for the reconstructed parameters.
    """
    T = float(sample_time)
    if not (math.isfinite(T) and T > 0.0):
        raise ValueError(f"sample_time must be a positive number of seconds, got {sample_time!r}")
    if discretisation not in _DISCRETISATIONS:
        raise ValueError(f"discretisation must be one of {_DISCRETISATIONS}, got "
                         f"{discretisation!r}")
    outputs = _checked_outputs(outputs, sensor_fault_output)

    p = params
    n, r = 6, 4
    E = np.diag([1.0] * r + [0.0] * (n - r))
    A = np.zeros((len(RHO), n, n))
    B = np.zeros((len(RHO), n, 1))
    for i, rho in enumerate(RHO):
        a_c, b_c = _continuous_matrices(p, rho)
        # Algebraic rows 5-6 (both discretisations): 0 = T (accel(Z1, u)) - T Z2.
        A[i, r:, :r] = T * a_c[2:, :]
        A[i, r:, r:] = -T * np.eye(n - r)
        B[i, r:, :] = T * b_c[2:, :]
        if discretisation == "euler":
            A[i, :r, :r] = np.eye(r)
            A[i, 0, 2] = A[i, 1, 3] = T  # angles from velocities
            A[i, 2, 4] = A[i, 3, 5] = T  # velocities from accelerations
        else:
            aug = np.zeros((r + 1, r + 1))
            aug[:r, :r] = a_c
            aug[:r, r:] = b_c
            phi = scipy.linalg.expm(aug * T)
            A[i, :r, :r] = phi[:r, :r]
            B[i, :r, :] = phi[:r, r:]

    A += 0.0  # turn the -0.0 of "-T * 0" into +0.0 (cosmetic, for printing)
    C = np.zeros((len(outputs), n))
    for row, name in enumerate(outputs):
        C[row, STATE_NAMES.index(name)] = 1.0
    Fa = B.copy() if actuator_fault else None
    Fs = None
    if sensor_fault_output is not None:
        Fs = np.zeros((len(outputs), 1))
        Fs[outputs.index(sensor_fault_output), 0] = 1.0
    fault_names = (("fa",) if actuator_fault else ()) + (("fs",) if Fs is not None else ())
    return DescriptorTSModel.from_matrices(
        E, A, B, C, Fa=Fa, Fs=Fs,
        state_names=STATE_NAMES,
        input_names=("u",),
        output_names=outputs,
        fault_names=fault_names,
        sample_time=T,
    )


def _checked_outputs(outputs: Sequence[str] | str, sensor_fault_output: str | None
                     ) -> tuple[str, ...]:
    """The output names as a tuple: known state names, no repeats, the faulty one among them."""
    if isinstance(outputs, str):
        outputs = (outputs,)
    outputs = tuple(outputs)
    if not outputs:
        raise ValueError("outputs must name at least one state")
    for name in outputs:
        if name not in STATE_NAMES:
            raise ValueError(f"outputs: unknown output name {name!r}; expected one of "
                             f"{STATE_NAMES}")
    if len(set(outputs)) != len(outputs):
        raise ValueError(f"outputs: repeated output name in {outputs}")
    if sensor_fault_output is not None and sensor_fault_output not in outputs:
        raise ValueError(f"sensor_fault_output: {sensor_fault_output!r} is not one of the "
                         f"outputs {outputs}")
    return outputs


def sector_weights(link_angle) -> np.ndarray:
    """Membership functions of the sector nonlinearity ``sin(x) = rho(x) x``.

    ``mu_2 = sin(x)/x`` (1 at ``x = 0``, computed as ``np.sinc(x/pi)``) and
    ``mu_1 = 1 - mu_2``, so ``(mu_1 rho_1 + mu_2 rho_2) x = sin(x)`` exactly with
    ``rho_1 = 0``, ``rho_2 = 1``.  The weights are convex (each in ``[0, 1]``) only while
    ``|x| <= pi`` (see :func:`sector_ok`); outside they are returned unclipped.

    Parameters
    ----------
    link_angle : float or array_like
        Premise variable ``thl`` (rad), any shape.

    Returns
    -------
    ndarray, shape (..., 2)
        ``[mu_1, mu_2]`` along the last axis.
    """
    x = np.asarray(link_angle, dtype=float)
    mu2 = np.sinc(x / np.pi)
    return np.stack([1.0 - mu2, mu2], axis=-1)


def premise_from_estimate(x1, u=None) -> np.ndarray:
    """Rule weights from the augmented estimate ``X1 = [Z1; f]`` (eq. 17: ``mu_i(wh_k)``).

    The premise is the link angle, the second entry of ``X1``; ``u`` does not enter it (it
    is accepted to match the general premise ``wh = (X1h, u)``).  Unlike
    :func:`sector_weights`, the weights are projected onto the convex set (``mu_2`` clipped
    to ``[0, 1]``): an *estimate* may leave the sector during a transient, and the observer
    (17) needs convex weights (eq. 5).  Inside the sector the two functions agree exactly.

    Parameters
    ----------
    x1 : array_like, shape (..., r + n_f)
    u : array_like, optional

    Returns
    -------
    ndarray, shape (..., 2)
        ``[1 - mu_2, mu_2]`` with ``mu_2 = clip(sin(x)/x, 0, 1)``, ``x = x1[..., 1]``.
    """
    x1 = np.asarray(x1, dtype=float)
    if x1.ndim == 1:  # one estimate per observer step: the same operations on a scalar
        y = x1[1] / np.pi
        t = np.pi * (y if y != 0 else 1.0e-20)  # as np.sinc: sin(pi y) / (pi y)
        mu2 = min(max(np.sin(t) / t, 0.0), 1.0)
        return np.array((1.0 - mu2, mu2))
    mu2 = np.clip(np.sinc(x1[..., 1] / np.pi), 0.0, 1.0)
    return np.stack([1.0 - mu2, mu2], axis=-1)


def sector_ok(link_angle) -> bool:
    """Whether the sector ``rho(thl) in [0, 1]`` holds: ``|thl| <= pi`` everywhere.

    ``NaN`` counts as outside the sector.
    """
    x = np.asarray(link_angle, dtype=float)
    return bool(np.all(np.abs(x) <= np.pi))


def _sinc_lipschitz() -> float:
    """``max_x |d/dx (sin x / x)|``, the global Lipschitz constant of ``mu_2`` (~0.4362).

    The derivative ``(x cos x - sin x) / x^2`` is largest in magnitude at ``x ~ 2.08`` and
    decays like ``1/x`` beyond, so a fine grid on ``[0, 20]`` finds the maximum.
    Clipping ``mu_2`` to ``[0, 1]`` (:func:`premise_from_estimate`) does not increase it.
    """
    x = np.linspace(1e-6, 20.0, 400_001)
    return float(np.max(np.abs((x * np.cos(x) - np.sin(x)) / x**2)))


SINC_LIPSCHITZ = _sinc_lipschitz()


def premise_mismatch_lipschitz(aug, link_angle_bound: float) -> float:
    """Lipschitz constant ``ell`` of the robot's premise mismatch on ``|thl| <= bound``.

    With weights from the estimate, the error dynamics (27) carry the mismatch
    ``Delta = (mu_2(thl_hat) - mu_2(thl)) (Qt_2 - Qt_1) X1`` (the robot's ``Rt``, ``Tt``
    and ``U`` are the same in both rules).  For the Euler model ``Qt_2 - Qt_1`` has one
    non-zero column, the link angle's, so ``|Delta| <= L_mu |gamma_thl| |d| |thl|`` with
    ``d`` that column and ``L_mu`` = :data:`SINC_LIPSCHITZ`: on ``|thl| <= bound``,
    ``|Delta| <= ell |gamma1|`` with ``ell = L_mu |d| bound``.

    Parameters
    ----------
    aug : observer.AugmentedModel
        The robot's augmented model (two rules).
    link_angle_bound : float
        The region: the true link angle stays within ``+-link_angle_bound`` (rad).

    Raises
    ------
    ValueError
        The model is not of that form (e.g. the ZOH discretisation, where ``Qt_2 - Qt_1``
        has more than one non-zero column).
    """
    if aug.q != 2:
        raise ValueError(f"premise_mismatch_lipschitz: needs the two-rule robot, got q = {aug.q}")
    dQ = aug.Qt[1] - aug.Qt[0]
    col = STATE_NAMES.index("link_angle")
    others = np.delete(dQ, col, axis=1)
    if np.abs(others).max() > 1e-12 or not (
        np.allclose(aug.Rt[1], aug.Rt[0]) and np.allclose(aug.Tt[1], aug.Tt[0])
        and np.allclose(aug.U[1], aug.U[0])
    ):
        raise ValueError(
            "observer.method: 'lipschitz' is derived for the Euler robot model, where the "
            "rules differ only in the gravity term on the link angle; use discretisation = "
            "'euler' or method 'l2'"
        )
    if not link_angle_bound > 0:
        raise ValueError(f"link_angle_bound: must be positive, got {link_angle_bound!r}")
    return SINC_LIPSCHITZ * float(np.linalg.norm(dQ[:, col])) * float(link_angle_bound)
