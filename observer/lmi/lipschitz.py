"""The premise mismatch ``Delta`` (second term of eq. 27) treated as Lipschitz in the error
on a stated region, ``|Delta| <= ell |gamma1|``; with the S-procedure, for all ``(j, h)``::

    [[-b^2 P + tau ell^2 I, 0, (P psi)'], [0, -tau I, P], [P psi, P, -P]] < 0

certifies decay rate ``b`` of the error *with* the unmeasured premise while the trajectory
stays where ``ell`` holds.  Needs ``Tt_i``, ``U_i`` common to all rules (then ``Delta``
does not depend on the gains).  ``data["ell"]`` is the constant.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from observer.decomposition import AugmentedModel
from observer.lmi.core import BlockIndex, LmiFamily, Var, block_matrix, pairs_only
from observer.lmi.decay import closed_loop, lyapunov_and_gains


def variables(aug: AugmentedModel, data: Mapping) -> list[Var]:
    """``P``, ``L`` and the S-procedure multiplier ``tau`` (1, 1)."""
    return [*lyapunov_and_gains(aug, data), Var("tau", (1, 1), True)]


def blocks(aug: AugmentedModel, beta: float, v: Mapping, idx: BlockIndex,
           data: Mapping) -> np.ndarray:
    """The S-procedure blocks for the index pairs ``(j, h)``."""
    n1, K, b2 = aug.n1, idx[0].size, beta**2
    A1 = closed_loop(aug, v, idx)
    negP = np.broadcast_to(-v["P"], (K, n1, n1))
    tau = v["tau"][0, 0]
    ell2 = float(data["ell"]) ** 2
    eye = np.broadcast_to(np.eye(n1), (K, n1, n1))
    zero = np.zeros((K, n1, n1))
    posP = -negP
    return block_matrix([
        [b2 * negP + tau * ell2 * eye, zero, np.swapaxes(A1, 1, 2)],
        [zero, -tau * eye, posP],
        [A1, posP, negP],
    ])


FAMILY = LmiFamily("lipschitz", variables, blocks, pairs_only, collapse_h=False)
