"""A certificate for gains that are already fixed (any method): the mean-value LMI of
:mod:`observer.lmi.meanvalue` with ``L_j = P W_j``, an LMI in ``P`` only.

``data["vertices"]`` (nv, n1, n1) are the matrices ``Qt(s_v)`` (the rules ``Qt_i`` for
the premise-known certificate), ``data["gains"]`` (q, n1, p) the gains ``W_j``.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from observer.decomposition import AugmentedModel
from observer.lmi.core import BlockIndex, LmiFamily, Var
from observer.lmi.decay import contraction
from observer.lmi.meanvalue import vertex_count


def variables(aug: AugmentedModel, data: Mapping) -> list[Var]:
    """``P`` (n1, n1) symmetric only."""
    return [Var("P", (aug.n1, aug.n1), True)]


def closed_loops(aug: AugmentedModel, data: Mapping, idx: BlockIndex) -> np.ndarray:
    """``Qt(s_v) - W_j Tt_h`` for the index triples."""
    vv, jj, hh = idx
    return np.asarray(data["vertices"])[vv] - np.asarray(data["gains"])[jj] @ aug.Tt[hh]


def blocks(aug: AugmentedModel, beta: float, v: Mapping, idx: BlockIndex,
           data: Mapping) -> np.ndarray:
    """``[[-b^2 P, (P A)'], [P A, -P]]`` for ``A = Qt(s_v) - W_j Tt_h``."""
    return contraction(v["P"] @ closed_loops(aug, data, idx), v["P"], beta)


FAMILY = LmiFamily("given-gains", variables, blocks, vertex_count)
