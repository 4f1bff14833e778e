"""The robot's physical parameters, read from a compiled MuJoCo model (docs/method.md section 8).

Everything is read by the names of the model's elements (joints ``motor`` and ``link``,
tendon ``spring``, actuator ``motor``, resolved in :mod:`testbed.robot.elements`):

* :func:`read_robot_parameters`: the physical parameters (inertias, spring, damping, gear,
  mass, centre-of-mass distance, gravity) of *any* model with those elements, a perturbed
  plant with friction or saturation included;
* :func:`check_model_form`: the strict check that a model is of the form the ODE of
  :mod:`testbed.robot.ts_model` assumes, which the observer's nominal model must pass
  (it lives here, beside the reader, because :meth:`RobotParameters.from_mujoco` is the
  check followed by the reader);
* :data:`SCALED_FIELD`: the parameters a scenario's ``[plant.perturb].scale`` may scale
  and the :class:`RobotParameters` field each one scales (read by the scenario's schema
  and by :mod:`testbed.plant.perturb`).

:meth:`RobotParameters.from_mujoco` is the check followed by the reader, so the observer's
model and the simulated plant share one source of truth.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path

import mujoco
import numpy as np

from testbed.errors import PlantModelError
from testbed.robot.elements import (
    HingeGeometry,
    RobotElements,
    UnmodelledEffects,
    _hinge_geometries,
    _spring_coefficients,
    keep_mujoco_warnings_in_the_counters,
    read_unmodelled_effects,
)
from testbed.robot.names import SCALED_FIELD, STATE_NAMES, STATE_UNITS

__all__ = [
    "SCALED_FIELD",
    "STATE_NAMES",
    "STATE_UNITS",
    "RobotParameters",
    "check_model_form",
    "read_robot_parameters",
]


#: Relative tolerance for the form checks of :func:`check_model_form` (values read back
#: from a compiled model agree with each other to rounding, ~1e-16).
_STRUCT_RTOL = 1e-9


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
        keep_mujoco_warnings_in_the_counters()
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
