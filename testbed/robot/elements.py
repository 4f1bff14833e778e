"""The robot's named elements in a compiled MuJoCo model, and what the T-S model lacks.

Joints ``motor`` and ``link``, fixed tendon ``spring``, actuator ``motor``
(:class:`RobotElements`, resolved by name, never by raw index), the hinge geometry at
``qpos0`` (:class:`HingeGeometry`), and :func:`read_unmodelled_effects`: what a plant has
that the T-S model does not (friction losses, spring damping, a control range).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import mujoco
import numpy as np

from testbed.errors import PlantModelError

__all__ = [
    "HingeGeometry",
    "RobotElements",
    "UnmodelledEffects",
    "element_id",
    "keep_mujoco_warnings_in_the_counters",
    "read_unmodelled_effects",
]


def keep_mujoco_warnings_in_the_counters() -> None:
    """MuJoCo's default warning handler prints and appends to ``MUJOCO_LOG.TXT`` in the
    working directory. A plant's warnings are read from ``data.warning`` instead
    (:meth:`testbed.plant.FlexibleJointPlant.check_warnings`, the summary's
    ``mujoco_warnings``), so a handler that does nothing is installed, unless the caller
    has installed one.  Called before every compile and simulation of the testbed (the
    plant, :meth:`~testbed.robot.parameters.RobotParameters.from_mjcf`, the recording's
    geometry), so that no command needs to install it up front (and import MuJoCo)."""
    if mujoco.get_mju_user_warning() is None:
        mujoco.set_mju_user_warning(_ignore)


def _ignore(message: str) -> None:
    """A MuJoCo warning: counted in ``data.warning`` by MuJoCo itself; nothing to do here."""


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
