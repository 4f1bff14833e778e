"""Decay rate with the premise known: a common ``P > 0`` and ``L_j`` with
``[[-b^2 P, (P Qt_j - L_j Tt_h)'], [P Qt_j - L_j Tt_h, -P]] < 0`` for all ``(j, h)``
(docs/method.md section 7)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from observer.decomposition import AugmentedModel
from observer.lmi.core import BlockIndex, LmiFamily, Var, block_matrix, pairs_only


def lyapunov_and_gains(aug: AugmentedModel, data: Mapping) -> list[Var]:
    """``P`` (n1, n1) symmetric and ``L_j = P W_j`` (q, n1, p)."""
    return [Var("P", (aug.n1, aug.n1), True), Var("L", (aug.q, aug.n1, aug.p), False)]


def closed_loop(aug: AugmentedModel, v: Mapping, idx: BlockIndex) -> np.ndarray:
    """``P psi_jh = P Qt_j - L_j Tt_h`` (eq. 28) for the index pairs."""
    _, jj, hh = idx
    return v["P"] @ aug.Qt[jj] - v["L"][jj] @ aug.Tt[hh]


def contraction(A: np.ndarray, P: np.ndarray, beta: float) -> np.ndarray:
    """``[[-b^2 P, A'], [A, -P]]`` for each ``A = P psi`` of the stack."""
    negP = np.broadcast_to(-P, (A.shape[0],) + P.shape)
    return block_matrix([[beta**2 * negP, np.swapaxes(A, 1, 2)], [A, negP]])


def blocks(aug: AugmentedModel, beta: float, v: Mapping, idx: BlockIndex,
           data: Mapping) -> np.ndarray:
    """The decay blocks for the index pairs ``(j, h)``."""
    return contraction(closed_loop(aug, v, idx), v["P"], beta)


FAMILY = LmiFamily("decay", lyapunov_and_gains, blocks, pairs_only, collapse_h=False)
