"""The paper's Theorem (31): blocks built from (28)-(30) and (38)-(40) with ``L_j = Y1 W_j``
and a Schur complement, one for every ``(i, j, h)`` (docs/method.md section 6)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from observer.decomposition import AugmentedModel
from observer.lmi.core import BlockIndex, LmiFamily, Var, block_matrix, every_rule


def variables(aug: AugmentedModel, data: Mapping) -> list[Var]:
    """``Y1, Y2`` (n1, n1) symmetric and ``L_j = Y1 W_j`` (q, n1, p)."""
    n1 = aug.n1
    return [Var("Y1", (n1, n1), True), Var("Y2", (n1, n1), True),
            Var("L", (aug.q, n1, aug.p), False)]


def blocks(aug: AugmentedModel, beta: float, v: Mapping, idx: BlockIndex,
           data: Mapping) -> np.ndarray:
    """``[[G_i' Y2 G_i - diag(b^2 Y1, b^2 Y2, 0), (Y1 Phi_ijh)'], [Y1 Phi_ijh, -Y1]]``."""
    ii, jj, hh = idx
    Qt, Tt, Rt, U = aug.Qt, aug.Tt, aug.Rt, aug.U
    n1, K, b2 = aug.n1, ii.size, beta**2
    L, Y1, Y2 = v["L"], v["Y1"], v["Y2"]
    A1 = Y1 @ Qt[jj] - L[jj] @ Tt[hh]
    A2 = L[jj] @ (Tt[ii] - Tt[hh]) - Y1 @ (Qt[ii] - Qt[jj])
    A3 = L[jj] @ (U[ii] - U[hh]) - Y1 @ (Rt[ii] - Rt[jj])
    G = np.concatenate([np.zeros((K, n1, n1)), Qt[ii], Rt[ii]], axis=2)
    tl = np.swapaxes(G, 1, 2) @ Y2 @ G
    tl[:, :n1, :n1] -= b2 * Y1
    tl[:, n1 : 2 * n1, n1 : 2 * n1] -= b2 * Y2
    Y1Phi = np.concatenate([A1, A2, A3], axis=2)
    return block_matrix([[tl, np.swapaxes(Y1Phi, 1, 2)],
                         [Y1Phi, np.broadcast_to(-Y1, (K, n1, n1))]])


FAMILY = LmiFamily("paper", variables, blocks, every_rule, lyapunov=("Y1", "Y2"))
