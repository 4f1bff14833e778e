"""The flexible joint robot as a discrete-time T-S descriptor model (docs/method.md section 8).

The continuous-time model (docs/method.md section 8, the robot of the paper's section 4) is

.. math::

    J_m \\ddot\\theta_m = -k(\\theta_m - \\theta_l) - B_v \\dot\\theta_m + K_\\tau (u + f_a)

    J_l \\ddot\\theta_l = k(\\theta_m - \\theta_l) - B_l \\dot\\theta_l - m g h \\sin\\theta_l

(``B_l = 0`` in the reference robot).  With ``z = [thm, thl, wm, wl, am, al]`` the paper's
eq. (43) is its Euler discretisation at ``T = 0.012 s`` written as a singular model with
``r = 4`` differential and 2 algebraic variables, and ``sin(thl)`` handled by the sector
nonlinearity ``sin(x) = rho(x) x``, ``rho(x) = sin(x)/x`` in ``[0, 1]`` for ``|x| <= pi``
(two rules: ``rho = 0`` and ``rho = 1``), or on a narrower sector ``|x| <= R``
(``[model] sector_rad``) in ``[sin(R)/R, 1]`` (rules ``rho = sin(R)/R`` and ``rho = 1``,
:func:`testbed.robot.premise.sector_rho`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from observer.model import DescriptorTSModel
from observer.numeric_cache import cached_expm
from testbed.robot.parameters import STATE_NAMES, RobotParameters
from testbed.robot.premise import sector_rho

__all__ = [
    "RHO",
    "continuous_dynamics",
    "robot_ts_model",
]


#: Rule values of the sector variable ``rho = sin(thl)/thl`` on the default sector
#: ``|thl| <= pi``: rule 1 ``rho = 0``, rule 2 ``rho = 1`` (``sector_rho(pi)``).
RHO = (0.0, 1.0)

_DISCRETISATIONS = ("euler", "zoh")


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


def continuous_matrices(params: RobotParameters, rho: float) -> tuple[np.ndarray, np.ndarray]:
    """Continuous ``A_c`` (4x4) and ``B_c`` (4x1) on ``Z1 = [thm, thl, wm, wl]`` for one rule
    (``rho``: the sector value of ``sin(thl) / thl``; 1 is the ODE linearised at rest)."""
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
    sector_rad: float = math.pi,
) -> DescriptorTSModel:
    """The robot as a two-rule discrete-time T-S singular model, eq. (43) of the paper.

    ``E = diag(I_4, 0_2)``.  With ``"euler"`` (the paper's discretisation) rule ``i``
    (``rho_1 = 0``, ``rho_2 = 1``; ``rho_1 = sin(R)/R`` on a sector ``R < pi``) reads, for
    ``z = [thm, thl, wm, wl, am, al]``:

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
    sector_rad : float
        The sector ``|thl| <= R`` the rules describe, ``0 < R <= pi``: rule values
        ``rho_1 = sin(R)/R`` (0 at the default ``pi``) and ``rho_2 = 1``
        (:func:`testbed.robot.premise.sector_rho`; ``[model] sector_rad``).

    Returns
    -------
    observer.DescriptorTSModel
        Two rules; ``D = Da = 0``; fault names ``("fa", "fs")`` (those present, actuator
        first); input name ``"u"``; ``sample_time = T``.

    Raises
    ------
    ValueError
        Unknown output name, repeated output, ``sensor_fault_output`` not among the
        outputs, unknown ``discretisation``, a non-positive ``sample_time``, or
        ``sector_rad`` outside ``(0, pi]``.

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
    rhos = sector_rho(sector_rad)

    p = params
    n, r = 6, 4
    E = np.diag([1.0] * r + [0.0] * (n - r))
    A = np.zeros((len(rhos), n, n))
    B = np.zeros((len(rhos), n, 1))
    for i, rho in enumerate(rhos):
        a_c, b_c = continuous_matrices(p, rho)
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
            phi = cached_expm(aug * T)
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
