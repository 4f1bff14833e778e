"""The simulated plant: the MuJoCo model of the flexible joint robot behind named accessors.

In the manner of a dm_control suite domain, :class:`FlexibleJointPlant` reads and writes
MuJoCo only through element names (joints ``motor`` and ``link``, actuator ``motor``, tendon
``spring`` and the named sensors); addresses are resolved once from the names with
``mj_name2id`` in the constructor.

Timing convention.  ``set_input(u_k, fa_k)`` holds ``ctrl = u_k + fa_k`` over the next
``advance(n)`` physics steps (a zero-order hold).  Between two advances the state is that
at ``t_k``; :meth:`descriptor_state` then returns
``z_k = [thm, thl, wm, wl, am, al]`` with the accelerations produced by the input applied
from ``t_k`` on, as in the algebraic rows 5-6 of the descriptor model (docs/method.md
section 8).  Call :meth:`set_input` before :meth:`descriptor_state` for a consistent ``z_k``.

MuJoCo facts this module relies on: after ``mj_step`` the arrays computed by
the forward pass (``sensordata``, ``qacc``, ``ten_length``) belong to the state *before*
the step, so every reader of such a quantity runs ``mj_forward`` first; ``qpos``, ``qvel``
and ``time`` are current.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from testbed.errors import BadInputError, PlantModelError
from testbed.plant.perturb import apply_perturbation
from testbed.robot.elements import element_id, keep_mujoco_warnings_in_the_counters
from testbed.scenario import ROBOT_MJCF

if TYPE_CHECKING:
    from testbed.scenario import PerturbConfig

__all__ = [
    "DEFAULT_MJCF",
    "INTEGRATORS",
    "FlexibleJointPlant",
]

#: The robot file, ``<repo>/mjcf/flexible_joint_robot.xml``.
DEFAULT_MJCF: Path = ROBOT_MJCF  # in a checkout or inside an installed wheel

#: Integrator names accepted by :class:`FlexibleJointPlant` (MJCF spelling).
INTEGRATORS: dict[str, mujoco.mjtIntegrator] = {
    "Euler": mujoco.mjtIntegrator.mjINT_EULER,
    "RK4": mujoco.mjtIntegrator.mjINT_RK4,
    "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
    "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
}

_JOINTS = ("motor", "link")
_SENSORS = ("motor_angle", "link_angle", "motor_velocity", "link_velocity", "spring_deflection")


class FlexibleJointPlant:
    """MuJoCo simulation of the single-link flexible joint robot.

    Parameters
    ----------
    mjcf_path : str or Path
        MJCF file; default :data:`DEFAULT_MJCF`.  ``mjcf/scene.xml`` works as well.
    integrator : {"RK4", "Euler", "implicit", "implicitfast"} or None
        Override the file's integrator (matched case-insensitively); ``None`` keeps it.
    timestep : float or None
        Override the file's physics step in seconds; ``None`` keeps it.
    perturbation : testbed.scenario.PerturbConfig or None
        Changes to the compiled model (:func:`testbed.plant.perturb.apply_perturbation`), applied
        after compiling and before the integrator and timestep overrides; ``None`` (or a
        nominal one) simulates the file as it is.  The plant may then hold friction,
        damping or saturation that the observer's model does not.

    Attributes
    ----------
    model : mujoco.MjModel
    data : mujoco.MjData

    Raises
    ------
    FileNotFoundError
        ``mjcf_path`` does not exist.
    testbed.errors.BadInputError
        Unknown integrator name, invalid timestep, or a required named element (joints
        ``motor``/``link``, actuator ``motor``, tendon ``spring``) is missing
        (:class:`~testbed.errors.PlantModelError`), or a perturbation factor is refused
        (:class:`~testbed.errors.BadInputError`).
    """

    def __init__(
        self,
        mjcf_path: str | Path = DEFAULT_MJCF,
        *,
        integrator: str | None = None,
        timestep: float | None = None,
        perturbation: PerturbConfig | None = None,
    ) -> None:
        path = Path(mjcf_path)
        if not path.is_file():
            raise FileNotFoundError(f"MJCF file not found: {path}")
        keep_mujoco_warnings_in_the_counters()
        self.model: mujoco.MjModel = mujoco.MjModel.from_xml_path(str(path))
        apply_perturbation(self.model, perturbation)
        if integrator is not None:
            by_lower = {key.lower(): value for key, value in INTEGRATORS.items()}
            if not isinstance(integrator, str) or integrator.lower() not in by_lower:
                raise BadInputError(f"integrator: unknown integrator {integrator!r}; expected "
                                    f"one of {tuple(INTEGRATORS)}")
            self.model.opt.integrator = by_lower[integrator.lower()]
        if timestep is not None:
            try:
                step = float(timestep)
            except (TypeError, ValueError):
                step = math.nan
            if not (math.isfinite(step) and step > 0):
                raise BadInputError(f"timestep: must be a positive number of seconds, got "
                                    f"{timestep!r}")
            self.model.opt.timestep = step
        self.data: mujoco.MjData = mujoco.MjData(self.model)

        m = self.model
        joint_ids = {n: element_id(m, mujoco.mjtObj.mjOBJ_JOINT, n, "joint") for n in _JOINTS}
        self._qpos_m = int(m.jnt_qposadr[joint_ids["motor"]])
        self._qpos_l = int(m.jnt_qposadr[joint_ids["link"]])
        self._dof_m = int(m.jnt_dofadr[joint_ids["motor"]])
        self._dof_l = int(m.jnt_dofadr[joint_ids["link"]])
        element_id(m, mujoco.mjtObj.mjOBJ_TENDON, "spring", "tendon")
        act = element_id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, "motor", "actuator")
        self._ctrl = int(m.actuator_ctrladr[act]) if hasattr(m, "actuator_ctrladr") else act
        self._sensor_adr: dict[str, int] = {}
        for name in _SENSORS:
            self._sensor_adr[name] = self._sensor_address(name)
        self._u = 0.0
        self._fa = 0.0
        self.reset()

    # ---------------------------------------------------------------- helpers
    def _sensor_address(self, name: str) -> int:
        sid = element_id(self.model, mujoco.mjtObj.mjOBJ_SENSOR, name, "sensor")
        if self.model.sensor_dim[sid] != 1:
            raise PlantModelError(f"sensor {name!r}: not scalar (dim "
                                  f"{self.model.sensor_dim[sid]})")
        return int(self.model.sensor_adr[sid])

    def _forward(self) -> None:
        """Recompute the forward pass so derived quantities belong to the current state."""
        mujoco.mj_forward(self.model, self.data)

    # ------------------------------------------------------------- commands
    def reset(
        self,
        motor_angle: float = 0.0,
        link_angle: float = 0.0,
        motor_velocity: float = 0.0,
        link_velocity: float = 0.0,
    ) -> None:
        """Reset time, warnings and input to zero and set the state (rad, rad/s)."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._qpos_m] = motor_angle
        self.data.qpos[self._qpos_l] = link_angle
        self.data.qvel[self._dof_m] = motor_velocity
        self.data.qvel[self._dof_l] = link_velocity
        self._u = 0.0
        self._fa = 0.0
        self.data.ctrl[self._ctrl] = 0.0
        self._forward()

    def set_input(self, u: float, actuator_fault: float = 0.0) -> None:
        """Set the motor voltage held over the next :meth:`advance`.

        The actuator fault adds to the voltage before the gear (``Fa = B``):
        ``ctrl = u + fa``, so the motor torque is ``K_tau (u + fa)``.

        Raises
        ------
        ValueError
            ``u`` or ``actuator_fault`` is not finite.
        """
        u = float(u)
        fa = float(actuator_fault)
        if not (math.isfinite(u) and math.isfinite(fa)):
            raise ValueError(f"set_input: input and fault must be finite, got u={u}, fa={fa}")
        self._u = u
        self._fa = fa
        self.data.ctrl[self._ctrl] = u + fa

    def advance(self, n_steps: int) -> None:
        """Run ``n_steps`` physics steps (``mj_step``) with the control held."""
        n = int(n_steps)
        if n != n_steps or n < 0:
            raise ValueError(f"advance: n_steps must be a non-negative integer, got {n_steps!r}")
        if n:
            mujoco.mj_step(self.model, self.data, n)

    # ------------------------------------------------------------ accessors
    def time(self) -> float:
        """Simulation time in seconds."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Physics step in seconds."""
        return float(self.model.opt.timestep)

    @property
    def u(self) -> float:
        """Voltage last set by :meth:`set_input` (without the fault)."""
        return self._u

    @property
    def actuator_fault(self) -> float:
        """Actuator fault last set by :meth:`set_input`."""
        return self._fa

    def motor_angle(self) -> float:
        """Motor angle ``thm`` (rad)."""
        return float(self.data.qpos[self._qpos_m])

    def link_angle(self) -> float:
        """Link angle ``thl`` (rad), 0 hanging down."""
        return float(self.data.qpos[self._qpos_l])

    def motor_velocity(self) -> float:
        """Motor angular velocity ``wm`` (rad/s)."""
        return float(self.data.qvel[self._dof_m])

    def link_velocity(self) -> float:
        """Link angular velocity ``wl`` (rad/s)."""
        return float(self.data.qvel[self._dof_l])

    def spring_deflection(self) -> float:
        """Spring deflection ``thm - thl`` (rad), from the ``spring_deflection`` sensor."""
        return self.sensor("spring_deflection")

    def accelerations(self) -> tuple[float, float]:
        """Motor and link angular accelerations (rad/s^2) at the current state and ctrl.

        Runs ``mj_forward`` (no integration), so the values are the right-hand side of
        the ODE of docs/method.md section 8 at the current state with the current input.
        """
        self._forward()
        qacc = self.data.qacc
        return float(qacc[self._dof_m]), float(qacc[self._dof_l])

    def descriptor_state(self) -> np.ndarray:
        """Descriptor state ``z = [thm, thl, wm, wl, am, al]`` at the current time.

        The accelerations belong to the current ctrl, i.e. to the input applied from now
        on, which is what the algebraic rows 5-6 of eq. (43) express.
        """
        self._forward()
        d = self.data
        return np.array([
            d.qpos[self._qpos_m],
            d.qpos[self._qpos_l],
            d.qvel[self._dof_m],
            d.qvel[self._dof_l],
            d.qacc[self._dof_m],
            d.qacc[self._dof_l],
        ])

    def sensor(self, name: str) -> float:
        """Value of the scalar sensor ``name`` at the current state.

        Runs ``mj_forward`` first: after ``mj_step`` ``sensordata`` still holds the values
        of the state before the step.

        Raises
        ------
        ValueError
            No sensor of that name, or it is not scalar.
        """
        adr = self._sensor_adr.get(name)
        if adr is None:
            adr = self._sensor_address(name)
            self._sensor_adr[name] = adr
        self._forward()
        return float(self.data.sensordata[adr])

    @property
    def constraint_free(self) -> bool:
        """No constraint can become active: no limits, friction loss, equality, contact.

        Then ``qacc`` is the unconstrained acceleration, a function of the state and the
        control alone (no solver, no warm start), which :meth:`rollout` relies on.
        """
        m = self.model
        flags = int(m.opt.disableflags)
        if flags & int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT):
            return True
        contacts = not flags & int(mujoco.mjtDisableBit.mjDSBL_CONTACT) and (
            m.npair > 0 or bool(np.any(m.geom_contype) and np.any(m.geom_conaffinity)))
        return not (contacts or m.neq or m.nflex or np.any(m.jnt_limited)
                    or np.any(m.tendon_limited) or np.any(m.dof_frictionloss)
                    or np.any(m.tendon_frictionloss))

    def rollout(self, u: np.ndarray, actuator_fault: np.ndarray, n_steps: int
                ) -> tuple[np.ndarray, np.ndarray] | None:
        """Samples of an open-loop run from the current state in one ``mujoco.rollout``.

        Sample ``k`` holds ``ctrl = u[k] + actuator_fault[k]`` over ``n_steps`` physics
        steps (a zero-order hold), as :meth:`set_input` then :meth:`advance` would; every
        step is ``mj_step`` on this plant's data (``mujoco.rollout`` sets the control
        before each step and records the state after it).  Row ``k`` of the result is
        what :meth:`descriptor_state` and :meth:`qpos` return after ``set_input`` at
        ``t_k``: the accelerations by ``mj_forward`` at the recorded state with that
        control, the same numbers as long as :attr:`constraint_free` (no warm-started
        solver).  The data ends, like the loop's, after the last sample's steps.

        Returns
        -------
        (z, qpos) : (N, 6) and (N, nq), or None
            None when MuJoCo warned: ``mujoco.rollout`` stops stepping at a warning, the
            per-sample loop does not (the caller runs that instead).

        Raises
        ------
        ValueError
            An input or fault is not finite (as :meth:`set_input`).
        """
        from mujoco import rollout

        bad = ~(np.isfinite(u) & np.isfinite(actuator_fault))
        if bad.any():
            k = int(np.argmax(bad))
            self.set_input(u[k], actuator_fault[k])  # raises its ValueError
        ctrl = np.asarray(u, float) + np.asarray(actuator_fault, float)  # set_input's sum
        m, n = self.model, len(ctrl)
        spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
        state0 = np.empty(mujoco.mj_stateSize(m, spec))
        mujoco.mj_getState(m, self.data, state0, spec)
        control = np.zeros((1, n * n_steps, m.nu))
        control[0, :, self._ctrl] = np.repeat(ctrl, n_steps)
        states = rollout.rollout(m, self.data, state0[None], control)[0][0]
        if any(stat.number for stat in self.data.warning):
            return None
        samples = np.concatenate([state0[None], states[n_steps - 1 : (n - 1) * n_steps :
                                                        n_steps]])
        qpos0 = mujoco.mj_stateSize(m, mujoco.mjtState.mjSTATE_TIME)
        qvel0 = qpos0 + m.nq
        z = np.empty((n, 6))
        z[:, :4] = samples[:, [qpos0 + self._qpos_m, qpos0 + self._qpos_l,
                               qvel0 + self._dof_m, qvel0 + self._dof_l]]
        scratch = mujoco.MjData(m)
        qacc, ctrl_k = scratch.qacc, ctrl.tolist()
        for k in range(n):
            mujoco.mj_setState(m, scratch, samples[k], spec)
            scratch.ctrl[self._ctrl] = ctrl_k[k]
            mujoco.mj_forward(m, scratch)
            z[k, 4], z[k, 5] = qacc[self._dof_m], qacc[self._dof_l]
        self._u, self._fa = float(u[-1]), float(actuator_fault[-1])
        return z, samples[:, qpos0 : qpos0 + m.nq].copy()

    def qpos(self) -> np.ndarray:
        """Copy of ``data.qpos``."""
        return self.data.qpos.copy()

    def check_warnings(self) -> list[str]:
        """MuJoCo warnings raised since the last :meth:`reset`, one line each.

        Reads the ``data.warning`` counters (``mjtWarning``); an empty list means none.
        """
        messages = []
        for i, stat in enumerate(self.data.warning):
            if stat.number > 0:
                try:
                    label = mujoco.mjtWarning(i).name
                except ValueError:  # pragma: no cover - a warning type newer than the enum
                    label = f"warning {i}"
                messages.append(f"{label}: raised {stat.number} time(s), last info "
                                f"{stat.lastinfo}")
        return messages
