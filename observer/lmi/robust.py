"""Robust l2 form: the plant is not the observer's model (issue 9, "robust to the plant").

The observer runs on the nominal model (``aug``); the plant is any of the stated plant
rule matrices ``Qt^v, Rt^v, Tt^v, U^v`` (``data["plant"]``, e.g. every rule of every
vertex of a parameter box), plus optionally an unmodelled residual ``r`` in the plant's
update (``data["residual"]``).  With ``e = X1_hat - X1`` and weights from the estimate,

    e+ = psi_jh e + [(Qt_j - Qt^v) - W_j (Tt_h - Tt^v)] X1 + [(Rt_j - Rt^v) - W_j (U_h - U^v)] u - r

a convex combination over ``(v, j, h)``.  With ``w = [X1; u; r]`` and the fault part of the
error ``Cz e`` as performance output (bounded-real lemma, as for ``noise``)::

    [[-b^2 P, 0, (P psi)', Cz'], [0, -kappa^2 I, (P G)', 0], [P psi, P G, -P, 0],
     [Cz, 0, 0, -I]] < 0,   P G = [P dQt - L_j dTt, P dRt - L_j dU, -P]

(``dQt = Qt_j - Qt^v``, ``dTt = Tt_h - Tt^v``, ...).

for every ``(v, j, h)`` gives ``sum |Cz e|^2 <= kappa^2 sum |w|^2 + V(0)`` and, for constant
signals, a fault-estimate bias ``|Cz e| <= kappa |w|`` (the DC gain is below the l2 gain).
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
    varying_columns,
)
from observer.lmi.decay import closed_loop
from observer.lmi.noise import performance_output
from observer.lmi.noise import variables as bounded_real_variables

PLANT_KEYS = ("Qt", "Rt", "Tt", "U")


def variables(aug: AugmentedModel, data: Mapping) -> list[Var]:
    """``P``, ``L`` and ``kappa2 = kappa^2`` (1, 1)."""
    return bounded_real_variables(aug, data)


def plant_count(aug: AugmentedModel, data: Mapping) -> int:
    """``outer``: the first index runs over the stated plant matrices."""
    return int(np.shape(data["plant"]["Qt"])[0])


def model_error_coupling(aug: AugmentedModel, v: Mapping, idx: BlockIndex,
                         data: Mapping) -> np.ndarray:
    """``P G`` for the triples ``(plant v, j, h)``: (K, n1, n1 + m [+ n1])."""
    vv, jj, hh = idx
    L, P, plant = v["L"], v["P"], data["plant"]
    parts = [P @ (aug.Qt[jj] - plant["Qt"][vv]) - L[jj] @ (aug.Tt[hh] - plant["Tt"][vv]),
             P @ (aug.Rt[jj] - plant["Rt"][vv]) - L[jj] @ (aug.U[hh] - plant["U"][vv])]
    if data.get("residual"):
        parts.append(np.broadcast_to(-P, (vv.size, aug.n1, aug.n1)))
    return np.concatenate(parts, axis=2)


def blocks(aug: AugmentedModel, beta: float, v: Mapping, idx: BlockIndex,
           data: Mapping) -> np.ndarray:
    """The bounded-real blocks (:func:`~observer.lmi.core.bounded_real`) of the model
    error; ``data["w_columns"]`` as for ``l2``."""
    PG = model_error_coupling(aug, v, idx, data)
    if data.get("w_columns") is not None:
        PG = PG[:, :, data["w_columns"]]
    return bounded_real(v["P"], closed_loop(aug, v, idx), PG, v["kappa2"][0, 0], beta,
                        performance_output(aug))


def active_model_error(aug: AugmentedModel, plant: Mapping, residual: bool) -> np.ndarray:
    """Entries of ``w`` whose column of ``P G`` is not identically zero (exact to drop).

    Column ``c`` of ``X1`` (of ``u``) drops when column ``c`` of ``Qt`` and ``Tt`` (of
    ``Rt`` and ``U``) is the same in every nominal rule and every plant matrix; the
    residual's columns never drop.
    """
    x1 = varying_columns(aug.Qt, plant["Qt"]) | varying_columns(aug.Tt, plant["Tt"])
    u = varying_columns(aug.Rt, plant["Rt"]) | varying_columns(aug.U, plant["U"])
    keep = [x1, u] + ([np.ones(aug.n1, dtype=bool)] if residual else [])
    active = np.flatnonzero(np.concatenate(keep))
    return active if active.size else np.arange(1)


def disturbance(aug: AugmentedModel, data: Mapping) -> np.ndarray:
    """``LmiFamily.disturbance``: the rows of ``w = [X1; u (; r)]`` in a block."""
    width = aug.n1 * (2 if data.get("residual") else 1) + aug.Rt.shape[2]
    return disturbance_rows(aug, width, data)


FAMILY = LmiFamily(
    "robust", variables, blocks, plant_count, attenuation="kappa2",
    reductions=lambda aug, data: {"w_columns": active_model_error(aug, data["plant"],
                                                                  bool(data.get("residual")))},
    disturbance=disturbance)
