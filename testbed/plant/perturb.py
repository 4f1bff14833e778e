"""Perturbations of the plant's compiled MuJoCo model: the plant is not the observer's model.

:func:`apply_perturbation` changes a compiled :class:`mujoco.MjModel` in place from a
scenario's ``[plant.perturb]`` (:class:`testbed.scenario.PerturbConfig`): multiplicative
factors on the physical parameters of docs/method.md section 8, each acting on its parameter
alone, and the effects the T-S model does not have (Coulomb friction, extra viscous damping,
actuator saturation) through MuJoCo's own fields.  The observer's model is built from a
separate compiled model and is never touched here.  The delays of ``PerturbConfig`` are
the runner's (they act on samples, not on physics).

MuJoCo keeps constants derived from the mass properties (``body_subtreemass``,
``dof_M0``, ``dof_invweight0``, ``actuator_acc0``, ...); after changing mass, inertia or
gear in a compiled model, ``mj_setConst`` recomputes them.  It does not clear the
compiler's "same frame" and "simple body" shortcuts, which must be dropped by hand when a
centre of mass moves off its body frame.

:func:`plant_parameters` and :func:`relative_mismatch` give the summary what MuJoCo
simulates next to what the observer was designed on.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from testbed.errors import BadInputError
from testbed.robot.elements import RobotElements, read_unmodelled_effects
from testbed.robot.parameters import SCALED_FIELD, RobotParameters, read_robot_parameters

if TYPE_CHECKING:
    from testbed.scenario.schema import PerturbConfig

__all__ = [
    "apply_perturbation",
    "plant_parameters",
    "relative_mismatch",
]

_FIELD = "plant.perturb"


def apply_perturbation(model: mujoco.MjModel, perturb: PerturbConfig | None) -> None:
    """Change a compiled plant model in place by a scenario's ``[plant.perturb]``.

    ``scale`` factors (each on one physical parameter, all others held, read back by
    :func:`testbed.robot.parameters.read_robot_parameters`):

    * ``link_mass``: ``m``; ``J_l`` and ``h`` held, so the link's inertia about its centre
      of mass becomes ``J_l - m' h^2 -`` armature (its whole inertia tensor is scaled, which
      keeps it physical as long as that is positive);
    * ``link_inertia``: ``J_l``; ``m`` and ``h`` held (the centre-of-mass inertia absorbs it);
    * ``com_distance``: ``h`` (the centre of mass moves away from or towards the axis along
      its offset); ``J_l`` and ``m`` held;
    * ``spring_stiffness``: ``k`` (tendon stiffness); ``motor_damping``: ``B_v``;
    * ``motor_inertia``: ``J_m`` (motor armature and rotor inertia both scaled);
    * ``torque_constant``: ``K_tau`` (actuator gear).

    Unmodelled effects: ``motor_frictionloss_nm`` / ``link_frictionloss_nm`` set the dofs'
    ``frictionloss``; ``motor_extra_damping_nms`` / ``link_damping_nms`` add to their
    ``dof_damping`` (after ``motor_damping`` scaled it); ``ctrl_limit_v`` limits the motor
    actuator's control to ``[-v, v]`` (``ctrllimited``), so ``u + fa`` saturates.  Finally
    ``mj_setConst`` makes the derived constants consistent.  A perturbation that changes
    nothing physical (``None``, nominal, or delays only) leaves the model untouched, bit
    for bit.

    Parameters
    ----------
    model : mujoco.MjModel
        A compiled model with the robot's named elements.
    perturb : testbed.scenario.PerturbConfig or None

    Raises
    ------
    testbed.errors.BadInputError
        A factor that is unknown, not a positive finite number, or that makes the model
        non-physical (e.g. a negative inertia about the link's centre of mass); one line
        naming the field.  The model is not changed then.
    """
    if perturb is None or not _changes_physics(perturb):
        return
    scale, link = _checked(model, perturb)  # every check before any change
    ids = RobotElements.find(model)
    _write_link(model, ids, link)
    _scale_motor_inertia(model, ids, scale.get("motor_inertia", 1.0))
    dof_m, dof_l = ids.dof(model, "motor"), ids.dof(model, "link")
    model.tendon_stiffness[ids.spring] *= scale.get("spring_stiffness", 1.0)
    model.dof_damping[dof_m] *= scale.get("motor_damping", 1.0)
    model.actuator_gear[ids.actuator, 0] *= scale.get("torque_constant", 1.0)
    _add_unmodelled_effects(model, ids, perturb, dof_m, dof_l)
    mujoco.mj_setConst(model, mujoco.MjData(model))


def _checked(model: mujoco.MjModel, perturb: PerturbConfig
             ) -> tuple[dict[str, float], tuple[float, np.ndarray, float] | None]:
    """The checked scale factors and the link's new mass properties (nothing written)."""
    scale = _checked_factors(perturb.scale)
    if perturb.ctrl_limit_v is not None and not (
            math.isfinite(perturb.ctrl_limit_v) and perturb.ctrl_limit_v > 0.0):
        raise BadInputError(f"{_FIELD}.ctrl_limit_v: must be a positive voltage, got "
                            f"{perturb.ctrl_limit_v!r}")
    ids = RobotElements.find(model)
    return scale, _link_mass_properties(model, ids, read_robot_parameters(model), scale)


def _changes_physics(perturb: PerturbConfig) -> bool:
    """Whether anything of the compiled model changes (the delays are not the model's)."""
    return (any(factor != 1.0 for factor in perturb.scale.values())
            or bool(perturb.motor_frictionloss_nm or perturb.link_frictionloss_nm
                    or perturb.motor_extra_damping_nms or perturb.link_damping_nms)
            or perturb.ctrl_limit_v is not None)


def _checked_factors(scale: Mapping[str, float]) -> dict[str, float]:
    out = {}
    for key, value in scale.items():
        if key not in SCALED_FIELD:
            raise BadInputError(f"{_FIELD}.scale.{key}: unknown parameter; expected one of "
                                f"{tuple(SCALED_FIELD)}")
        factor = float(value)
        if not (math.isfinite(factor) and factor > 0.0):
            raise BadInputError(f"{_FIELD}.scale.{key}: must be a positive factor, got "
                                f"{value!r}")
        out[key] = factor
    return out


def _link_mass_properties(model: mujoco.MjModel, ids: RobotElements, nominal: RobotParameters,
                          scale: Mapping[str, float]) -> tuple[float, np.ndarray, float] | None:
    """New ``(mass, ipos, inertia factor)`` of the link body, or ``None`` if unchanged.

    Targets ``m' = s_m m``, ``h' = s_h h``, ``J_l' = s_J J_l``; the inertia about the axis
    through the centre of mass must become ``I' = J_l' - m' h'^2 - armature`` (parallel-axis
    theorem), reached by scaling the body's principal inertias by ``I' / I``.
    """
    s_m, s_h, s_j = (scale.get(k, 1.0) for k in ("link_mass", "com_distance", "link_inertia"))
    if s_m == s_h == s_j == 1.0:
        return None
    body = int(model.jnt_bodyid[ids.link_joint])
    mass = nominal.mass * s_m
    h = nominal.com_distance * s_h
    armature = float(model.dof_armature[ids.dof(model, "link")])
    i_com = nominal.link_inertia - nominal.mass * nominal.com_distance**2 - armature
    i_new = nominal.link_inertia * s_j - mass * h * h - armature
    changed = ", ".join(f"{k} = {scale[k]:g}" for k in ("link_mass", "com_distance",
                                                        "link_inertia") if k in scale)
    if not i_new > 0.0:
        raise BadInputError(
            f"{_FIELD}.scale: {changed} makes the link's inertia about its centre of mass "
            f"non-positive (J_l - m h^2 - armature = {i_new:.6g} kg m^2): J_l must exceed m h^2")
    if not i_com > 0.0:
        raise BadInputError(f"{_FIELD}.scale: {changed}: the link has no inertia about its "
                            "centre of mass to change")
    axis = np.asarray(model.jnt_axis[ids.link_joint], dtype=float)
    axis = axis / np.linalg.norm(axis)
    offset = np.asarray(model.body_ipos[body], dtype=float) - model.jnt_pos[ids.link_joint]
    along = (axis @ offset) * axis
    ipos = model.jnt_pos[ids.link_joint] + along + s_h * (offset - along)
    return mass, ipos, i_new / i_com


def _write_link(model: mujoco.MjModel, ids: RobotElements,
                link: tuple[float, np.ndarray, float] | None) -> None:
    if link is None:
        return
    mass, ipos, inertia_factor = link
    body = int(model.jnt_bodyid[ids.link_joint])
    model.body_mass[body] = mass
    model.body_inertia[body] *= inertia_factor
    if not np.array_equal(ipos, model.body_ipos[body]):
        model.body_ipos[body] = ipos
        # The compiler's shortcuts assume the inertial frame's position is the body's.
        if model.body_sameframe[body] not in (mujoco.mjtSameFrame.mjSAMEFRAME_NONE,
                                              mujoco.mjtSameFrame.mjSAMEFRAME_BODYROT):
            model.body_sameframe[body] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE
        if model.body_simple[body]:
            model.body_simple[:] = 0
            model.dof_simplenum[:] = 0


def _scale_motor_inertia(model: mujoco.MjModel, ids: RobotElements, factor: float) -> None:
    """``J_m = armature + I_rotor,axis``: scale both, so ``J_m`` scales by ``factor``."""
    if factor == 1.0:
        return
    model.dof_armature[ids.dof(model, "motor")] *= factor
    model.body_inertia[int(model.jnt_bodyid[ids.motor_joint])] *= factor


def _add_unmodelled_effects(model: mujoco.MjModel, ids: RobotElements, perturb: PerturbConfig,
                            dof_m: int, dof_l: int) -> None:
    if perturb.motor_frictionloss_nm:
        model.dof_frictionloss[dof_m] = perturb.motor_frictionloss_nm
    if perturb.link_frictionloss_nm:
        model.dof_frictionloss[dof_l] = perturb.link_frictionloss_nm
    model.dof_damping[dof_m] += perturb.motor_extra_damping_nms
    model.dof_damping[dof_l] += perturb.link_damping_nms
    if perturb.ctrl_limit_v is not None:
        limit = float(perturb.ctrl_limit_v)
        model.actuator_ctrllimited[ids.actuator] = True
        model.actuator_ctrlrange[ids.actuator] = (-limit, limit)


def plant_parameters(model: mujoco.MjModel) -> dict:
    """What MuJoCo simulates, read back from a compiled (perturbed) plant, for the summary.

    Returns
    -------
    dict
        ``{"parameters": RobotParameters.to_dict(), "unmodelled": UnmodelledEffects.to_dict()}``
        from :func:`~testbed.robot.parameters.read_robot_parameters` and
        :func:`~testbed.robot.elements.read_unmodelled_effects` (JSON-serialisable).
    """
    return {
        "parameters": read_robot_parameters(model).to_dict(),
        "unmodelled": read_unmodelled_effects(model).to_dict(),
    }


def relative_mismatch(plant_params: RobotParameters | Mapping[str, float],
                      model_params: RobotParameters | Mapping[str, float]
                      ) -> dict[str, float | None]:
    """Relative mismatch ``(plant - model) / |model|`` per parameter.

    Parameters
    ----------
    plant_params, model_params : RobotParameters or mapping of str to float
        E.g. ``plant_parameters(plant.model)["parameters"]`` and the observer's
        ``RobotParameters``.

    Returns
    -------
    dict
        One entry per parameter of ``model_params``: the relative difference, ``0.0`` when
        both are zero, ``None`` when only the model's is zero (undefined; e.g. link damping
        added to a plant whose model has none: the absolute value is in the plant's
        parameters).
    """
    plant = plant_params.to_dict() if isinstance(plant_params, RobotParameters) else plant_params
    nominal = model_params.to_dict() if isinstance(model_params, RobotParameters) \
        else model_params
    out: dict[str, float | None] = {}
    for key, value in nominal.items():
        diff = float(plant[key]) - float(value)
        if value == 0.0:
            out[key] = 0.0 if diff == 0.0 else None
        else:
            out[key] = diff / abs(float(value))
    return out
