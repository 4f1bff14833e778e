"""The exact lift of the bounded-real blocks (observer.lmi.lift, issue 16): the lifted
problem has the original problem's optimum, its constraints hold at the original optimum
with ``X_g`` the Schur complement, and a lifted answer is verified on every original block."""

from __future__ import annotations

import numpy as np
import pytest
from model_factory import random_model

import observer.synthesis as synthesis
import observer.synthesis_build as synthesis_build
from observer import DescriptorTSModel, augmented_model, synthesize
from observer.certificate import ACCEPT
from observer.lmi import family
from observer.lmi.core import affine_map, assemble
from observer.lmi.lift import lift_common_principal


def near(q: int, seed: int = 0, spread: float = 0.05) -> DescriptorTSModel:
    """Close rules differing in all of ``A21`` with ``C2 != 0``: ``Tt`` differs between rules,
    so nothing collapses and the ``q^3`` blocks of l2 and robust are all distinct."""
    base = random_model(seed, q=1, r=4, n_alg=2, m=1, p=3, n_a=1, n_s=1)
    A = np.repeat(base.A, q, axis=0)
    A[:, 4:, :4] += spread * np.random.default_rng(seed + 1000).normal(size=(q, 2, 4))
    return DescriptorTSModel.from_matrices(base.E, A, base.B[0], base.C[0], Fa=base.Fa[0],
                                           Fs=base.Fs[0])


def method_data(method: str, q: int) -> dict:
    if method != "robust":
        return {}
    plant = augmented_model(near(q, spread=0.06))
    return {"plant": {k: getattr(plant, k) for k in ("Qt", "Rt", "Tt", "U")}}


def problem(method: str, q: int = 4):
    aug = augmented_model(near(q))
    data = {"ell": None, "vertices": None, "residual": False, **method_data(method, q)}
    return aug, synthesis.build_problem(family(method), aug, 0.95, 1e-4, "none", data)


def lifted_parts(lp):
    F, g, shape = affine_map(
        lambda v: assemble(lp.family, lp.aug, lp.beta, v, lp.relaxation, lp.data, lp.index),
        lp.variables)
    group = np.ravel_multi_index((lp.index[1], lp.index[2]), (lp.aug.q, lp.aug.q))
    w = lp.family.disturbance(lp.aug, lp.data)
    return F, g, shape, lift_common_principal(F, g, shape, group, w), w


@pytest.mark.parametrize("method", ["l2", "robust"])
def test_lift_is_used_and_keeps_the_optimum(method, monkeypatch):
    """kappa of the lifted problem = kappa of the blocks as written (solver tolerance)."""
    aug = augmented_model(near(4))
    extra = method_data(method, 4)
    lifted = synthesize(aug, method, 0.95, **extra)
    monkeypatch.setattr(synthesis_build, "LIFT_MIN_BLOCKS", 10**9)
    plain = synthesize(aug, method, 0.95, **extra)
    assert lifted.feasible and plain.feasible
    assert lifted.kappa == pytest.approx(plain.kappa, rel=1e-4)
    assert lifted.n_blocks == plain.n_blocks == 64


@pytest.mark.parametrize("method", ["l2", "robust"])
def test_lifted_answer_is_verified_on_every_original_block(method):
    aug, lp = problem(method)
    assert lp.lifted
    outcome = synthesis.solve_problem(lp, "CLARABEL")
    check = lp.check(outcome.x)
    assert check.max_block_eigenvalue <= -ACCEPT * lp.margin
    # the check assembles the blocks without the lift: all q^3 of them
    assert lp.index[0].size == aug.q**3


def test_lifted_constraints_hold_at_the_original_optimum(monkeypatch):
    """"Only if": at the optimum of the blocks as written, X_g = the Schur complement of
    Q_g + m I onto the coupled rows satisfies (a) and (b) of the lift."""
    monkeypatch.setattr(synthesis_build, "LIFT_MIN_BLOCKS", 10**9)
    aug, lp = problem("l2")
    assert not lp.lifted
    outcome = synthesis.solve_problem(lp, "CLARABEL")
    F, g, shape, lift, w = lifted_parts(lp)
    _, s, _ = shape
    m = lp.margin
    B = (F @ outcome.x + g).reshape(shape)
    c = np.setdiff1d(np.arange(s), w)
    nr = lift.n_coupled
    G = lift.common[2][0]
    _, first = np.unique(np.ravel_multi_index((lp.index[1], lp.index[2]), (aug.q,) * 2),
                         return_index=True)
    Qm = B[first][:, c][:, :, c] + m * np.eye(c.size)
    # the coupled rows r are the successor's: the last nr of c for l2
    o, r = np.arange(c.size - nr), np.arange(c.size - nr, c.size)
    S = -(Qm[:, r][:, :, r] - Qm[:, r][:, :, o] @ np.linalg.solve(Qm[:, o][:, :, o],
                                                                  Qm[:, o][:, :, r]))
    X = S
    assert nr == aug.n1  # the successor's rows
    y = np.concatenate([Xg[np.triu_indices(nr)] for Xg in X])
    z = np.concatenate([outcome.x, y])
    a = (lift.common[0] @ z + lift.common[1]).reshape(lift.common[2])
    b = (lift.coupling[0] @ z + lift.coupling[1]).reshape(lift.coupling[2])
    floor = np.zeros(b.shape[1:])
    floor[nr:, nr:] = m * np.eye(b.shape[1] - nr)
    assert a.shape[0] == G == aug.q**2
    assert np.linalg.eigvalsh(a + m * np.eye(a.shape[1]))[:, -1].max() <= 1e-6
    assert np.linalg.eigvalsh(b - floor)[:, 0].min() >= -1e-6


def test_no_lift_where_the_common_part_differs():
    """Grouped by the outer index (whose blocks do not share Q), the map refuses the lift."""
    _, lp = problem("l2")
    F, g, shape, _, w = lifted_parts(lp)
    assert lift_common_principal(F, g, shape, lp.index[0], w) is None


def test_small_problems_are_solved_as_written():
    """Below LIFT_MIN_BLOCKS the blocks go to the solver unchanged (answers as before)."""
    _, lp = problem("l2", q=2)
    assert lp.shape[0] < synthesis.LIFT_MIN_BLOCKS and not lp.lifted
    assert lp.solver_options == {}
