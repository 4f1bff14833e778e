"""The robot's names, in plain Python (no numpy, no MuJoCo): the state and the scaled fields.

Read by the scenario schema (``[plant.perturb].scale``, the output channels), so that
loading a scenario imports neither numpy nor MuJoCo (``testbed list``); re-exported by
:mod:`testbed.robot.parameters`.
"""

from __future__ import annotations

__all__ = [
    "SCALED_FIELD",
    "STATE_NAMES",
    "STATE_UNITS",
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


#: ``[plant.perturb].scale`` keys and the :class:`RobotParameters` field each one scales.
#: Each factor changes that parameter alone, the others held.
SCALED_FIELD = {
    "link_mass": "mass",                   # m, the link's mass (J_l and h held)
    "link_inertia": "link_inertia",        # J_l, the link's inertia about the axis
    "com_distance": "com_distance",        # h, the link's centre of mass from the axis
    "spring_stiffness": "stiffness",       # k
    "motor_inertia": "motor_inertia",      # J_m
    "motor_damping": "damping",            # B_v, the motor's viscous damping
    "torque_constant": "gear",             # K_tau, the actuator's gear (N m/V)
}
