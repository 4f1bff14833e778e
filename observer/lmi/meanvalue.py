"""The unmeasured premise through the differential mean value theorem (docs/method.md section 9).

With weights from the estimate and rules that reproduce the nonlinearity exactly, the
error obeys ``e+ = (Qt(s) - sum_j mu_j(hat) W_j Tt) e`` with ``s`` in a polytope whose
vertices the caller states as matrices ``Qt(s_v)`` (``data["vertices"]``, shape
(nv, n1, n1); e.g. :mod:`testbed.robot_certificates` for the robot).  One ``P > 0`` with

    [[-b^2 P, (P A_vjh)'], [P A_vjh, -P]] < 0,   P A_vjh = P Qt(s_v) - L_j Tt_h

for every vertex ``v`` and every rule ``j`` (and ``h``, when ``Tt`` differs between rules)
proves decay ``b`` of the error while the trajectory stays where the vertices hold: the
conditions are affine in ``s`` and in the weights, so the vertices suffice.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from observer.decomposition import AugmentedModel
from observer.lmi.core import BlockIndex, LmiFamily, Var
from observer.lmi.decay import contraction, lyapunov_and_gains


def variables(aug: AugmentedModel, data: Mapping) -> list[Var]:
    """``P`` and ``L_j = P W_j``, as for ``decay``."""
    return lyapunov_and_gains(aug, data)


def vertex_count(aug: AugmentedModel, data: Mapping) -> int:
    """``outer``: the first index runs over the stated vertices."""
    return int(np.shape(data["vertices"])[0])


def blocks(aug: AugmentedModel, beta: float, v: Mapping, idx: BlockIndex,
           data: Mapping) -> np.ndarray:
    """The contraction blocks for the triples ``(vertex, j, h)``."""
    vv, jj, hh = idx
    A = v["P"] @ np.asarray(data["vertices"])[vv] - v["L"][jj] @ aug.Tt[hh]
    return contraction(A, v["P"], beta)


FAMILY = LmiFamily("meanvalue", variables, blocks, vertex_count)
