"""The link-tracking controller and the accommodation law (docs/control.md, eqs. C1-C5).

* (C1) the reference of the link angle, ``r(t) = r_0 + sum_i a_i sin(w_i t + phi_i)``, and
  its derivatives, in closed form (:func:`reference`);
* (C2) the nominal feedforward: the link angle is a flat output of the robot's ODE
  (docs/method.md section 8), so ``r`` fixes the motor trajectory ``thm*``, ``wm*`` and the
  voltage ``u_ff`` that make the nominal model follow ``r`` exactly (:func:`feedforward`);
* (C3) the readings: ``y - fs_hat`` on the corrected channel (:func:`corrected`), the link
  rate from the measured link velocity or the backward difference of the link reading;
* (C4) the PD law ``u_cmd`` on those readings (:class:`TrackingLaw`);
* (C5) actuator accommodation ``u = sat(u_cmd - fa_hat)`` (:func:`accommodated`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from testbed.robot.parameters import RobotParameters
from testbed.scenario.control import ControlConfig

__all__ = [
    "Reference",
    "TrackingLaw",
    "accommodated",
    "corrected",
    "feedforward",
    "reference",
    "saturate",
]


@dataclass(frozen=True)
class Reference:
    """The reference ``r`` (C1) on the sample grid and the trajectory (C2) that tracks it.

    Attributes
    ----------
    r, r1 : (N,) the link-angle reference (rad) and its derivative (rad/s).
    motor_angle, motor_velocity : (N,) ``thm*``, ``wm*`` of (C2) (``r``, ``r'`` without
        feedforward).
    u_ff : (N,) the feedforward voltage of (C2) (zero without feedforward).
    """

    r: np.ndarray
    r1: np.ndarray
    motor_angle: np.ndarray
    motor_velocity: np.ndarray
    u_ff: np.ndarray


def reference(cfg: ControlConfig, t: np.ndarray, order: int = 4) -> list[np.ndarray]:
    """``[r, r', ..., r^(order)]`` of (C1) at the times ``t``, in closed form."""
    a = np.asarray(cfg.amplitudes_rad, dtype=float)
    w = np.asarray(cfg.frequencies_rad_s, dtype=float)
    phi = np.zeros_like(a) if cfg.phases_rad is None else np.asarray(cfg.phases_rad, float)
    arg = np.outer(np.asarray(t, dtype=float), w) + phi
    out = []
    for n in range(order + 1):
        # d^n/dt^n sin(w t + phi) = w^n sin(w t + phi + n pi / 2)
        out.append((a * w**n * np.sin(arg + n * math.pi / 2)).sum(axis=1))
    out[0] = out[0] + cfg.offset_rad
    return out


def feedforward(cfg: ControlConfig, params: RobotParameters, t: np.ndarray) -> Reference:
    """The reference (C1) and the nominal model's inverse along it (C2).

    From ``J_l thl'' = k (thm - thl) - B_l thl' - m g h sin thl`` with ``thl = r``::

        thm* = r + (J_l r'' + B_l r' + m g h sin r) / k
        wm*  = r' + (J_l r''' + B_l r'' + m g h cos(r) r') / k
        am*  = r'' + (J_l r'''' + B_l r''' + m g h (cos(r) r'' - sin(r) r'^2)) / k
        u_ff = (J_m am* + B_v wm* + k (thm* - r)) / K_tau

    Parameters
    ----------
    cfg : ControlConfig
    params : RobotParameters
        The observer's *nominal* model (``[model]``), never the plant.
    t : (N,) sample times.
    """
    r, r1, r2, r3, r4 = reference(cfg, t)
    if not cfg.feedforward:
        return Reference(r, r1, r, r1, np.zeros_like(r))
    p = params
    k, jl, bl, mgh = p.stiffness, p.link_inertia, p.link_damping, p.mgh
    sin_r, cos_r = np.sin(r), np.cos(r)
    thm = r + (jl * r2 + bl * r1 + mgh * sin_r) / k
    wm = r1 + (jl * r3 + bl * r2 + mgh * cos_r * r1) / k
    am = r2 + (jl * r4 + bl * r3 + mgh * (cos_r * r2 - sin_r * r1**2)) / k
    u_ff = (p.motor_inertia * am + p.damping * wm + k * (thm - r)) / p.gear
    return Reference(r, r1, thm, wm, u_ff)


def saturate(value: float, limit: float | None) -> float:
    """``value`` clipped to ``[-limit, limit]`` (unchanged without a limit)."""
    if limit is None:
        return value
    return min(max(value, -limit), limit)


def accommodated(u_cmd: float, fa_hat: float, limit: float | None) -> float:
    """(C5): the voltage sent to the motor, ``sat(u_cmd - fa_hat)``.

    The actuator adds ``fa`` to it, so the motor's voltage is ``u + fa = u_cmd + (fa -
    fa_hat)`` while the limit is not reached: the fault is cancelled up to the estimate's
    error.
    """
    return saturate(u_cmd - fa_hat, limit)


def corrected(reading: np.ndarray, column: int | None, fs_hat: float) -> np.ndarray:
    """(C3): the readings with ``fs_hat`` taken off the corrected channel (a copy)."""
    out = np.array(reading, dtype=float)
    if column is not None:
        out[column] -= fs_hat
    return out


class TrackingLaw:
    """The PD law (C4) on the controller's readings, one sample at a time.

    ``u_cmd = sat(u_ff + kp_m (thm* - thm~) + kd_m (wm* - wm~) + kp_l (r - thl~) +
    kd_l (r' - wl~))``. ``wl~`` is the measured link velocity when it is an output, else
    the backward difference ``(thl~_k - thl~_{k-1}) / T`` of the link readings (the D of a
    discrete PD on the link angle). A dropped reading (NaN) contributes no error: the
    law holds the reference for that term, like the ``pd`` input.

    Parameters
    ----------
    cfg : ControlConfig
    ref : Reference
        (C1)-(C2) on the sample grid.
    outputs : sequence of str
        The sampled channels, in the order of the readings.
    sample_time : float
    """

    def __init__(self, cfg: ControlConfig, ref: Reference, outputs, sample_time: float):
        self.cfg, self.ref, self.sample_time = cfg, ref, float(sample_time)
        names = list(outputs)
        self._col = {n: names.index(n) for n in ("motor_angle", "link_angle",
                                                 "motor_velocity", "link_velocity")
                     if n in names}
        self._previous_link = math.nan

    def reset(self) -> None:
        """Forget the previous link reading (before sample 0)."""
        self._previous_link = math.nan

    def _term(self, gain: float, target: float, reading: np.ndarray, name: str) -> float:
        """``gain (target - reading[name])``; 0 for a zero gain or a dropped reading."""
        if gain == 0.0 or name not in self._col:
            return 0.0
        value = reading[self._col[name]]
        return 0.0 if math.isnan(value) else gain * (target - value)

    def _link_rate_term(self, k: int, reading: np.ndarray) -> float:
        """``kd_l (r'_k - wl~_k)`` (C3-C4); remembers the link reading for ``k + 1``."""
        kd = self.cfg.link_kd
        if "link_velocity" in self._col:
            return self._term(kd, self.ref.r1[k], reading, "link_velocity")
        link = reading[self._col["link_angle"]]
        rate = (link - self._previous_link) / self.sample_time
        self._previous_link = link
        return 0.0 if kd == 0.0 or math.isnan(rate) else kd * (self.ref.r1[k] - rate)

    def command(self, k: int, reading: np.ndarray) -> float:
        """``u_cmd_k`` (C4) from sample ``k``'s (corrected) readings."""
        cfg, ref = self.cfg, self.ref
        u = (ref.u_ff[k]
             + self._term(cfg.motor_kp, ref.motor_angle[k], reading, "motor_angle")
             + self._term(cfg.motor_kd, ref.motor_velocity[k], reading, "motor_velocity")
             + self._term(cfg.link_kp, ref.r[k], reading, "link_angle")
             + self._link_rate_term(k, reading))
        return saturate(float(u), cfg.limit_v)
