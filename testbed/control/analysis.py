"""The closed loop linearised at ``thl = 0``: does feeding the estimates back keep it stable?

:func:`loop_matrix` assembles the linear closed loop of one sample: the robot's ODE
(docs/method.md section 8) linearised at rest and discretised exactly (zero-order hold
over ``T``), the PD law (C4) without feedforward (the error dynamics about the
trajectory), its backward difference of the link reading as one more state, the
accommodation (C5), and the observer (17) of one rule with its gains. Its spectral
radius per sample (:func:`loop_radius`) is the controller's own when the observer's
model is exact (the separation principle: the estimation error does not depend on ``u``)
and differs from it when it is not (docs/control.md, "The Euler observer breaks the
separation principle here"). Faults are zero: this is the homogeneous loop.

State ``s = [thm, thl, wm, wl, thl~_{k-1}, X1h]`` (``4 + 1 + n1``).
"""

from __future__ import annotations

import numpy as np

from observer.decomposition import AugmentedModel
from observer.numeric_cache import cached_expm
from testbed.robot.parameters import STATE_NAMES, RobotParameters
from testbed.robot.ts_model import continuous_matrices
from testbed.scenario.control import ControlConfig

__all__ = ["loop_matrix", "loop_radius", "plant_zoh"]

_N = 4  # [thm, thl, wm, wl]


def plant_zoh(params: RobotParameters, sample_time: float) -> tuple[np.ndarray, np.ndarray]:
    """``(Phi, Gamma)``: the ODE linearised at rest, exact over ``T`` with ``u`` held."""
    a, b = continuous_matrices(params, 1.0)  # at rest sin(thl) / thl = 1
    big = np.zeros((_N + 1, _N + 1))
    big[:_N, :_N] = a
    big[:_N, _N] = b[:, 0]
    e = cached_expm(big * sample_time)
    return e[:_N, :_N], e[:_N, _N]


def _control_row(cfg: ControlConfig, n: int, sample_time: float, *, fs_row: int | None,
                 fa_row: int | None) -> np.ndarray:
    """``u = K s``: the PD law (C4) on the corrected readings, then (C5)."""
    kd_l = cfg.link_kd / sample_time
    row = np.zeros(n)
    row[0], row[2] = -cfg.motor_kp, -cfg.motor_kd
    row[1], row[4] = -(cfg.link_kp + kd_l), kd_l
    if fs_row is not None:  # thl~ = thl - fs_hat in both the P and the difference
        row[fs_row] += cfg.link_kp + kd_l
    if fa_row is not None:
        row[fa_row] -= 1.0
    return row


def loop_matrix(cfg: ControlConfig, params: RobotParameters, aug: AugmentedModel,
                gains: np.ndarray, outputs, sample_time: float, *, rule: int = 1,
                actuator: bool = True, correct: bool = True) -> np.ndarray:
    """The one-sample matrix ``F`` of the linear closed loop, ``s_{k+1} = F s_k``.

    Parameters
    ----------
    cfg : ControlConfig
        The gains of (C4); the measured link velocity is not used (the backward
        difference is).
    params : RobotParameters
        The plant, linearised at rest.
    aug, gains : the observer's augmented model (16) and its gains ``W``; rule ``rule``
        of each (rule 2, index 1, is the one at ``thl = 0``).
    outputs : sequence of str
        The sampled channels (angles and velocities), in ``y``'s order.
    sample_time : float
    actuator, correct : bool
        Feed ``fa_hat`` back (C5); read the link angle as ``y - fs_hat`` (C3).
    """
    phi, gamma = plant_zoh(params, sample_time)
    n1 = aug.n1
    n = _N + 1 + n1
    base = _N + 1
    fs_row = base + aug.r + 1 if correct and aug.n_f > 1 else None
    fa_row = base + aug.r if actuator else None
    k_row = _control_row(cfg, n, sample_time, fs_row=fs_row, fa_row=fa_row)
    c = np.zeros((len(outputs), _N))
    for i, name in enumerate(outputs):
        c[i, STATE_NAMES.index(name)] = 1.0
    q, r, t, u, w = (aug.Qt[rule], aug.Rt[rule][:, 0], aug.Tt[rule], aug.U[rule][:, 0],
                     np.asarray(gains)[rule])
    f = np.zeros((n, n))
    f[:_N, :_N] = phi
    f[:_N] += np.outer(gamma, k_row)
    f[_N, 1] = 1.0  # the previous link reading
    if fs_row is not None:
        f[_N, fs_row] = -1.0
    # observer (17): X1h+ = Qt X1h + Rt u - W (Tt X1h + U u - C x)
    f[base:, base:] = q - w @ t
    f[base:, :_N] += w @ c
    f[base:] += np.outer(r - w @ u, k_row)
    return f


def loop_radius(*args, **kwargs) -> float:
    """The spectral radius of :func:`loop_matrix` (same arguments): < 1 is stable."""
    return float(np.max(np.abs(np.linalg.eigvals(loop_matrix(*args, **kwargs)))))
