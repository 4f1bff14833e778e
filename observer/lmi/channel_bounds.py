"""Certified cross-coupling bounds of GIVEN gains (``kalman_gains``, docs/method.md 12.4).

With the gains ``W`` fixed, the H2 bound of a channel ``c`` of
:func:`observer.lmi.separation.channels` (section 12.2) is a semidefinite program in its
matrix ``P_c`` alone: minimise ``trace(B_c' P_c B_c)`` subject to, for every error matrix
``psi`` of the design's set (``Qt_j - W_j Tt_h`` over ``(j, h)``, and ``Qt(s_v) - W_j
Tt_h`` on stated mean-value vertices),

    [[r_c^2 P_c - C_c' C_c, (P_c psi)'], [P_c psi, P_c]] >= margin I,

the Schur form of the dissipation inequality (D_c), affine in ``psi``: it then holds on
every convex blend of the set, so ``g_c = sqrt(B_c' P_c B_c)`` bounds the other faults'
error energy (and peak) after a unit change of fault ``c.fault`` exactly as for
``separation``.  The point is verified by assembling (D_c) itself,
``psi' P_c psi - r_c^2 P_c + C_c' C_c <= -margin / 2``, and ``P_c > 0``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from observer.decomposition import AugmentedModel
from observer.lmi.core import Var, block_matrix
from observer.lmi.sdp import solve_lmi
from observer.lmi.separation import Channel, SeparationWeights, channels

__all__ = ["ChannelBound", "cross_bounds", "error_matrices"]


@dataclass(frozen=True)
class ChannelBound:
    """One channel's certified bound (``None``: no verified point).

    Attributes
    ----------
    name : str
        ``cross_<i>``.
    bound, physical : float or None
        ``g_c`` in ``fault_scale`` units, and in SI (rad/V or V/rad for the robot).
    max_eigenvalue : float
        Largest eigenvalue of (D_c) over the set at the point (``<= -margin / 2`` holds).
    P : ndarray or None
    """

    name: str
    bound: float | None
    physical: float | None
    max_eigenvalue: float
    P: np.ndarray | None


def error_matrices(aug: AugmentedModel, W: np.ndarray, vertices: np.ndarray | None = None
                   ) -> np.ndarray:
    """``psi`` (K, n1, n1): ``Qt_j - W_j Tt_h`` for every ``(j, h)``, then ``Qt(s_v) - W_j
    Tt_h`` for every vertex and ``(j, h)``."""
    pairs = [(j, h) for j in range(aug.q) for h in range(aug.q)]
    out = [aug.Qt[j] - W[j] @ aug.Tt[h] for j, h in pairs]
    for A in ([] if vertices is None else np.asarray(vertices)):
        out += [A - W[j] @ aug.Tt[h] for j, h in pairs]
    return np.asarray(out)


def _blocks(psi: np.ndarray, c: Channel, name: str):
    def blocks(v):
        P = v[name]
        PA = P @ psi
        top = c.rate**2 * P - c.C.T @ c.C
        K = psi.shape[0]
        return -block_matrix([[np.broadcast_to(top, (K,) + top.shape),
                               np.swapaxes(PA, 1, 2)],
                              [PA, np.broadcast_to(P, (K,) + P.shape)]])
    return blocks


def _one(psi: np.ndarray, c: Channel, scale: np.ndarray, margin: float, solver: str
         ) -> ChannelBound:
    n1 = psi.shape[1]
    name = f"P_{c.name}"
    sdp = solve_lmi(_blocks(psi, c, name), [Var(name, (n1, n1), True)],
                    objective=lambda v: float(np.trace(c.B.T @ v[name] @ c.B)),
                    margin=margin, solver=solver)
    if sdp.values is None:
        return ChannelBound(c.name, None, None, np.inf, None)
    P = sdp.values[name]
    D = np.swapaxes(psi, 1, 2) @ P @ psi - c.rate**2 * P + c.C.T @ c.C
    worst = float(np.linalg.eigvalsh(D)[:, -1].max())
    if worst > -margin / 2 or np.linalg.eigvalsh(P)[0] <= 0:
        return ChannelBound(c.name, None, None, worst, P)
    g = float(np.sqrt(max(np.trace(c.B.T @ P @ c.B), 0.0)))
    others = [k for k in range(scale.size) if k != c.fault]
    return ChannelBound(c.name, g, g * max(scale[k] for k in others) / scale[c.fault],
                        worst, P)


def cross_bounds(aug: AugmentedModel, W: np.ndarray, fault_scale, *,
                 vertices: np.ndarray | None = None, margin: float = 1e-4,
                 solver: str = "CLARABEL") -> list[ChannelBound]:
    """The certified bound of each fault's cross channel for the gains ``W`` (module
    docstring); ``fault_scale`` the unit of each fault, as for ``separation``."""
    w = SeparationWeights.from_mapping({"cross": 1.0, "fault_scale": tuple(fault_scale)})
    chans = [c for c in channels(aug, w.checked(aug, 0.5)) if c.kind == "cross"]
    psi = error_matrices(aug, W, vertices)
    scale = np.asarray(w.fault_scale, dtype=float)
    return [_one(psi, c, scale, margin, solver) for c in chans]
