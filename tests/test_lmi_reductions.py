"""The exact reductions of the synthesis (issue 9, speed): blocks that do not depend on h
are kept once, identically-zero disturbance rows of l2 are dropped, kappa^2 is minimised
in one solve.  Each is checked against the full blocks it replaces."""

from __future__ import annotations

import numpy as np
import pytest
from model_factory import random_model

import observer.synthesis as synthesis
import observer.synthesis_solve as synthesis_solve
from observer import DescriptorTSModel, augmented_model, lmi_blocks, synthesize
from observer.lmi import family
from observer.lmi.core import assemble, index_grid, outputs_common
from observer.lmi.l2 import active_disturbance


def robot_like(q: int, seed: int = 0):
    """Rules that differ in one column of ``A21`` only (the robot's structure): ``Tt``, ``U``
    common (``C2 = 0``), ``Qt`` differing in one column, ``Rt`` common."""
    base = random_model(seed, q=1, r=4, n_alg=2, m=1, p=3, n_a=1, n_s=1)
    A = np.repeat(base.A, q, axis=0)
    A[:, 4:, 1] += 0.05 * np.random.default_rng(seed).normal(size=(q, 2))
    C = base.C[0].copy()
    C[:, 4:] = 0.0
    return DescriptorTSModel.from_matrices(base.E, A, base.B[0], C, Fa=base.Fa[0],
                                           Fs=base.Fs[0])


def random_point(aug, rng, with_k2=True):
    G = rng.normal(size=(aug.n1, aug.n1))
    v = {"P": G @ G.T + np.eye(aug.n1), "L": rng.normal(size=(aug.q, aug.n1, aug.p))}
    if with_k2:
        v["kappa2"] = np.array([[rng.uniform(0.5, 2.0)]])
    return v


@pytest.mark.parametrize("method", ["decay", "l2", "noise"])
def test_h_collapse_keeps_every_distinct_block(method):
    aug = augmented_model(robot_like(3))
    assert outputs_common(aug)
    v = random_point(aug, np.random.default_rng(1))
    full, index = lmi_blocks(method, aug, 0.8, v)
    fam = family(method)
    kept_index = index_grid(aug.q, "none", fam.outer(aug, {}), h_common=True)
    kept = assemble(fam, aug, 0.8, v, "none", {}, kept_index)
    assert kept.shape[0] * aug.q == full.shape[0]
    by_ij = {(int(i), int(j)): blk for i, j, blk in zip(*kept_index[:2], kept, strict=True)}
    for blk, (i, j, _) in zip(full, index, strict=True):
        # the same products of the same matrices: equal to the last bit
        np.testing.assert_array_equal(blk, by_ij[(int(i), int(j))])


def test_no_collapse_when_outputs_differ():
    aug = augmented_model(random_model(2, q=2))  # rule-dependent C
    assert not outputs_common(aug)


def test_dropped_disturbance_rows_only_remove_a_decoupled_minus_kappa2():
    aug = augmented_model(robot_like(2))
    cols = active_disturbance(aug)
    assert cols.tolist() == [1]  # only the column of the state whose A21 entry differs
    v = random_point(aug, np.random.default_rng(2))
    fam = family("l2")
    full = assemble(fam, aug, 0.9, v, "none", {})
    reduced = assemble(fam, aug, 0.9, v, "none", {"w_columns": cols})
    nw = aug.n1 + aug.m
    dropped = nw - cols.size
    k2 = v["kappa2"][0, 0]
    for f, r in zip(full, reduced, strict=True):
        want = np.sort(np.concatenate([np.linalg.eigvalsh(r), np.full(dropped, -k2)]))
        # eigvalsh of ~20x20 blocks with entries O(10): 1e-9 absolute
        np.testing.assert_allclose(np.linalg.eigvalsh(f), want, atol=1e-9)


def test_kappa_from_one_minimisation_is_near_the_optimum():
    """Below the returned kappa^2 (by more than GAMMA_SLACK allows) no verified point."""
    aug = augmented_model(robot_like(2))
    res = synthesize(aug, "l2", 0.95)
    assert res.feasible, res.reason
    fam = family("l2")
    lp = synthesis.build_problem(fam, aug, 0.95, res.margin, "none", {})
    lp.kappa_bound.value = res.kappa**2 / synthesis.GAMMA_SLACK**2
    synthesis_solve.run_solver(lp.feasibility, "CLARABEL")
    x = synthesis_solve.returned_point(lp, lp.feasibility)
    assert x is None or not lp.check(x).blocks_hold
