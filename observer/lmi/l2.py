"""The decay LMI plus the premise-mismatch term ``w = [X1; u]`` as a disturbance, with
minimal attenuation ``kappa``: ``V+ - b^2 V <= kappa^2 |w|^2`` for all ``(i, j, h)``::

    [[-b^2 P, 0, (P psi)'], [0, -kappa^2 I, (P Gamma)'], [P psi, P Gamma, -P]] < 0
    P Gamma = [L_j dTt_ih - P dQt_ij, L_j dU_ih - P dRt_ij]

(docs/method.md section 7).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from observer.decomposition import AugmentedModel
from observer.lmi.core import (
    BlockIndex,
    LmiFamily,
    Var,
    bounded_real,
    disturbance_rows,
    every_rule,
    varying_columns,
)
from observer.lmi.decay import closed_loop
from observer.lmi.noise import variables as bounded_real_variables


def variables(aug: AugmentedModel, data: Mapping) -> list[Var]:
    """``P``, ``L`` and ``kappa2 = kappa^2`` (1, 1)."""
    return bounded_real_variables(aug, data)


def active_disturbance(aug: AugmentedModel) -> np.ndarray:
    """Entries of ``w = [X1; u]`` whose column of ``P Gamma_ijh`` is not identically zero.

    Column ``c`` of ``P Gamma`` is zero for every decision when column ``c`` of ``Tt``
    and of ``Qt`` (for ``X1``), or of ``U`` and of ``Rt`` (for ``u``), is the same in every
    rule.  Such an entry only adds a decoupled ``-kappa^2`` to the block, which the other
    diagonal entries already bound, so dropping it is exact.  At least one entry is kept.
    """
    active = np.flatnonzero(np.concatenate([
        varying_columns(aug.Tt) | varying_columns(aug.Qt),
        varying_columns(aug.U) | varying_columns(aug.Rt)]))
    return active if active.size else np.arange(1)


def mismatch_coupling(aug: AugmentedModel, v: Mapping, idx: BlockIndex) -> np.ndarray:
    """``P Gamma_ijh``: the premise mismatch's input matrix times ``P``, (K, n1, n1 + m)."""
    ii, jj, hh = idx
    L, P = v["L"], v["P"]
    Qt, Tt, Rt, U = aug.Qt, aug.Tt, aug.Rt, aug.U
    return np.concatenate([L[jj] @ (Tt[ii] - Tt[hh]) - P @ (Qt[ii] - Qt[jj]),
                           L[jj] @ (U[ii] - U[hh]) - P @ (Rt[ii] - Rt[jj])], axis=2)


def blocks(aug: AugmentedModel, beta: float, v: Mapping, idx: BlockIndex,
           data: Mapping) -> np.ndarray:
    """The bounded-real blocks (:func:`~observer.lmi.core.bounded_real`, no ``Cz``) of the
    premise mismatch for the triples ``(i, j, h)``.

    ``data["w_columns"]`` (optional): keep only these entries of ``w``
    (:func:`active_disturbance`); all of them by default.
    """
    PG = mismatch_coupling(aug, v, idx)
    if data.get("w_columns") is not None:
        PG = PG[:, :, data["w_columns"]]
    return bounded_real(v["P"], closed_loop(aug, v, idx), PG, v["kappa2"][0, 0], beta)


def disturbance(aug: AugmentedModel, data: Mapping) -> np.ndarray:
    """``LmiFamily.disturbance``: the rows of ``w = [X1; u]`` in a block."""
    return disturbance_rows(aug, aug.n1 + aug.Rt.shape[2], data)


FAMILY = LmiFamily("l2", variables, blocks, every_rule, attenuation="kappa2",
                   reductions=lambda aug, data: {"w_columns": active_disturbance(aug)},
                   disturbance=disturbance)
