"""Decay rate plus the smallest l2 gain ``kappa`` from measurement noise ``v``
(``y = Tt X1 + v``, so ``gamma1+ = psi gamma1 + W v``) to the fault-estimation error
``Cz gamma1`` (bounded-real lemma), for all ``(j, h)``::

    [[-b^2 P, 0, (P psi)', Cz'], [0, -kappa^2 I, L_j', 0], [P psi, L_j, -P, 0],
     [Cz, 0, 0, -I]] < 0
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from observer.decomposition import AugmentedModel
from observer.lmi.core import BlockIndex, LmiFamily, Var, bounded_real, pairs_only
from observer.lmi.decay import closed_loop, lyapunov_and_gains


def variables(aug: AugmentedModel, data: Mapping) -> list[Var]:
    """``P``, ``L`` and ``kappa2 = kappa^2`` (1, 1)."""
    return [*lyapunov_and_gains(aug, data), Var("kappa2", (1, 1), True)]


def performance_output(aug: AugmentedModel) -> np.ndarray:
    """``Cz``: the fault part of the error (all of it for a model without faults)."""
    nz = aug.n_f if aug.n_f else aug.n1
    return np.eye(aug.n1)[aug.n1 - nz :]


def blocks(aug: AugmentedModel, beta: float, v: Mapping, idx: BlockIndex,
           data: Mapping) -> np.ndarray:
    """The bounded-real blocks (:func:`~observer.lmi.core.bounded_real`, ``G = L_j``) for
    the index pairs ``(j, h)``."""
    return bounded_real(v["P"], closed_loop(aug, v, idx), v["L"][idx[1]], v["kappa2"][0, 0],
                        beta, performance_output(aug))


FAMILY = LmiFamily("noise", variables, blocks, pairs_only, attenuation="kappa2", collapse_h=False)
