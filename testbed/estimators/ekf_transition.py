"""The EKF's transition in scalars: the robot's RK4 step over ``T`` and its exact Jacobian.

:func:`testbed.estimators.ekf.rk4_step` is the reference (arrays, the chain rule stage by
stage, ~120 us a step); :class:`RobotTransition` computes the same map in Python floats
(the state bit for bit: the same operations in the same order) and the same Jacobian to
rounding (~1e-15 relative), about ten times faster, for the EKF's prediction.

The Jacobian.  Write the augmented right-hand side ``d[s; fa]/dt`` of the ODE of
docs/method.md section 8 as ``g(s, fa)``; its Jacobian at a stage point ``c`` is
``A + cos(thl_c) E`` with ``A`` constant (the linear terms, the gravity term removed) and
``E = -(m g h / J_l) e_al e_thl'`` (the link acceleration's ``-m g h sin(thl) / J_l``).
Classical RK4 with step ``h``: the stage derivatives are ``K_1' = J_1``,
``K_2' = J_2 (I + h/2 K_1')``, ``K_3' = J_3 (I + h/2 K_2')``, ``K_4' = J_4 (I + h K_3')``
(``J_i = A + gamma_i E``, ``gamma_i = cos`` of the link angle at stage ``i``) and the
substep's Jacobian is ``I + h/6 (K_1' + 2 K_2' + 2 K_3' + K_4')``: a polynomial in
``gamma_1..gamma_4``, multilinear, whose every term is a product of consecutive stage
factors.  As ``E E = 0`` (``e_thl' e_al = 0``), a term that takes ``E`` from two adjacent
stages vanishes, so exactly the monomials ``1, g1, g2, g3, g4, g1 g3, g1 g4, g2 g4``
remain (:data:`MONOMIALS`; the others' coefficients are checked to be exactly zero when
the coefficients are built).  Their matrix coefficients are computed once by expanding
the products above; a sample's Jacobian is then the product over its substeps of
``C_0 + sum_m monomial_m C_m``: one small matrix product per substep instead of the
chain rule through sixteen stages.
"""

from __future__ import annotations

import math

import numpy as np

from testbed.estimators.noise_rule import _N_MECH, _mech_jacobian
from testbed.robot.parameters import RobotParameters

__all__ = [
    "MONOMIALS",
    "RobotTransition",
    "substep_jacobian_coefficients",
]

#: The stage subsets (bit ``i``: stage ``i + 1``) whose product of ``gamma`` has a nonzero
#: coefficient in a substep's Jacobian: no two adjacent stages (module docstring).
MONOMIALS = (0b0001, 0b0010, 0b0100, 0b1000, 0b0101, 0b1001, 0b1010)

_Poly = dict[int, np.ndarray]  # stage subset -> its (5, 5) matrix coefficient


def _times_stage(a: np.ndarray, e: np.ndarray, stage: int, poly: _Poly) -> _Poly:
    """``(A + gamma_stage E) poly``, expanded."""
    out: _Poly = {}
    for mask, m in poly.items():
        out[mask] = out.get(mask, 0.0) + a @ m
        bit = mask | (1 << stage)
        out[bit] = out.get(bit, 0.0) + e @ m
    return out


def _plus(x: _Poly, y: _Poly, scale: float) -> _Poly:
    """``x + scale y``."""
    out = dict(x)
    for mask, m in y.items():
        out[mask] = out.get(mask, 0.0) + scale * m
    return out


def substep_jacobian_coefficients(params: RobotParameters, h: float, n_state: int
                                  ) -> tuple[np.ndarray, np.ndarray]:
    """The matrix coefficients of one RK4 substep's Jacobian (module docstring).

    Parameters
    ----------
    params : RobotParameters
    h : float
        The substep (s).
    n_state : int
        Size of the augmented state ``[thm, thl, wm, wl, fa, (fs)]`` (5 or 6); the rows
        and columns past ``fa`` are the identity (random-walk faults).

    Returns
    -------
    c0 : (n, n)
        The constant coefficient.
    cg : (len(MONOMIALS), n * n)
        The coefficient of each monomial of :data:`MONOMIALS`, flattened.

    Raises
    ------
    AssertionError
        A monomial outside :data:`MONOMIALS` has a nonzero coefficient (the derivation
        above would be wrong).
    """
    jac = np.zeros((_N_MECH + 1, _N_MECH + 1))  # d [s; fa]' / d [s; fa] at thl = 0
    jac[:_N_MECH] = _mech_jacobian(params, np.zeros(_N_MECH))
    gravity = params.mgh / params.link_inertia
    a = jac.copy()
    a[3, 1] = jac[3, 1] + gravity  # the cos(thl) term taken out, as rk4_step's base
    e = np.zeros_like(a)
    e[3, 1] = -gravity
    eye: _Poly = {0: np.eye(_N_MECH + 1)}
    k1 = _times_stage(a, e, 0, eye)
    k2 = _times_stage(a, e, 1, _plus(eye, k1, 0.5 * h))
    k3 = _times_stage(a, e, 2, _plus(eye, k2, 0.5 * h))
    k4 = _times_stage(a, e, 3, _plus(eye, k3, h))
    step = _plus(eye, _plus(_plus(_plus(k1, k2, 2.0), k3, 2.0), k4, 1.0), h / 6.0)
    stray = [mask for mask, m in step.items()
             if mask and mask not in MONOMIALS and np.any(m != 0.0)]
    assert not stray, f"RK4 Jacobian: unexpected monomials {stray}"
    zero = np.zeros_like(a)

    def embed(m: np.ndarray, base: np.ndarray) -> np.ndarray:
        out = base.copy()
        out[: _N_MECH + 1, : _N_MECH + 1] = m
        return out

    c0 = embed(step[0], np.eye(n_state))
    cg = np.stack([embed(step.get(mask, zero), np.zeros((n_state, n_state))).ravel()
                   for mask in MONOMIALS])
    return c0, cg


class RobotTransition:
    """``(x, u) -> (x_next, F)``: the EKF's prediction of the robot over one sample.

    ``x = [thm, thl, wm, wl, fa, (fs)]``; the mechanical state is stepped by classical
    RK4 (``substeps`` steps of ``T / substeps``) with ``u + fa`` held, the faults are
    held; ``F = d x_next / d x`` (module docstring).  The state is that of
    :func:`~testbed.estimators.ekf.rk4_step` bit for bit, ``F`` equal to rounding.

    Parameters
    ----------
    params : RobotParameters
        The observer's nominal model.
    sample_time : float
    n_state : int
        5 (``fa``) or 6 (``fa, fs``).
    substeps : int
    """

    def __init__(self, params: RobotParameters, sample_time: float, n_state: int,
                 substeps: int) -> None:
        p = params
        self._rhs = (p.stiffness, p.damping, p.gear, p.motor_inertia, p.link_damping,
                     p.mgh, p.link_inertia)
        self.h = sample_time / substeps
        self.substeps = int(substeps)
        self.n = int(n_state)
        c0, cg = substep_jacobian_coefficients(p, self.h, self.n)
        self._coefficients = np.concatenate([c0.ravel()[None], cg])  # rows: 1, MONOMIALS
        self._shape = (self.substeps, self.n, self.n)

    def __call__(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The prediction ``(x_next, F)`` from ``x`` with the input ``u`` (``(1,)``)."""
        s0, s1, s2, s3, *faults = x.tolist()
        try:
            mech, monomials = self._rk4(s0, s1, s2, s3, u.item() + faults[0])
        except (ValueError, OverflowError):  # math.sin(inf): a diverged estimate
            nan = np.full(self.n, np.nan)
            return nan, np.full((self.n, self.n), np.nan)
        jacobians = (np.array(monomials).reshape(self.substeps, -1).dot(self._coefficients)
                     .reshape(self._shape))
        F = jacobians[-1]
        for j in jacobians[-2::-1]:
            F = F.dot(j)
        mech += faults
        return np.array(mech), F

    def _rk4(self, s0: float, s1: float, s2: float, s3: float, v: float
             ) -> tuple[list[float], list[float]]:
        """RK4 in scalars: ``rk4_step``'s operations in its order (``_rhs`` per stage:
        ``(-k d - B_v wm + K_tau v) / J_m`` and ``(k d - B_l wl - m g h sin thl) / J_l``
        with ``d = thm - thl``; ``total = k1 + 2 k2 + 2 k3 + k4``, summed in that order)
        and each substep's monomials ``1`` and :data:`MONOMIALS`.  One statement per
        number (no tuple packing: this is the EKF's inner loop)."""
        k, dm, gear, jm, dl, mgh, jl = self._rhs
        gv, h = gear * v, self.h
        hh, h6 = 0.5 * h, h / 6.0
        sin, cos = math.sin, math.cos
        monomials: list[float] = []
        for _ in range(self.substeps):
            sp = k * (s0 - s1)  # stage 1 at s: its slopes [s2, s3, p2, p3]
            p2 = (-sp - dm * s2 + gv) / jm
            p3 = (sp - dl * s3 - mgh * sin(s1)) / jl
            b0 = s0 + hh * s2  # stage 2 at b = s + h/2 k1
            b1 = s1 + hh * s3
            b2 = s2 + hh * p2
            b3 = s3 + hh * p3
            sp = k * (b0 - b1)
            q2 = (-sp - dm * b2 + gv) / jm
            q3 = (sp - dl * b3 - mgh * sin(b1)) / jl
            t0 = s2 + 2.0 * b2  # total = k1 + 2 k2 ...
            t1 = s3 + 2.0 * b3
            t2 = p2 + 2.0 * q2
            t3 = p3 + 2.0 * q3
            c0 = s0 + hh * b2  # stage 3 at c = s + h/2 k2
            c1 = s1 + hh * b3
            c2 = s2 + hh * q2
            c3 = s3 + hh * q3
            sp = k * (c0 - c1)
            r2 = (-sp - dm * c2 + gv) / jm
            r3 = (sp - dl * c3 - mgh * sin(c1)) / jl
            t0 = t0 + 2.0 * c2
            t1 = t1 + 2.0 * c3
            t2 = t2 + 2.0 * r2
            t3 = t3 + 2.0 * r3
            e0 = s0 + h * c2  # stage 4 at e = s + h k3
            e1 = s1 + h * c3
            e2 = s2 + h * r2
            e3 = s3 + h * r3
            sp = k * (e0 - e1)
            w2 = (-sp - dm * e2 + gv) / jm
            w3 = (sp - dl * e3 - mgh * sin(e1)) / jl
            g1 = cos(s1)
            g2 = cos(b1)
            g3 = cos(c1)
            g4 = cos(e1)
            s0 = s0 + h6 * (t0 + e2)
            s1 = s1 + h6 * (t1 + e3)
            s2 = s2 + h6 * (t2 + w2)
            s3 = s3 + h6 * (t3 + w3)
            monomials += (1.0, g1, g2, g3, g4, g1 * g3, g1 * g4, g2 * g4)
        return [s0, s1, s2, s3], monomials
