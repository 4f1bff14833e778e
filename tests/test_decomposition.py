"""Elimination of the algebraic variables (eq. 7-13) and fault augmentation (eq. 14-16).

The reference is always a direct solve of the descriptor equations (1): for given rule
weights, :meth:`DescriptorTSModel.step` solves the blended algebraic rows for ``Z2_k``
and evaluates the blended differential rows; that solve is itself checked against the
residual of eq. (1) here.  The reduced model (11)/(13) and the augmented model (15)-(16)
must reproduce the same trajectory.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from model_factory import blend, random_model

from observer import DescriptorTSModel, augmented_model, decompose
from observer.assumptions import check_blending_exact
from observer.decomposition import pairwise_difference

# No example database: the tests must not write files into the repository.
SETTINGS = settings(max_examples=25, deadline=None, database=None)

# Every quantity below is a short chain of dense products and one solve with a well
# conditioned A22 (random_model: |eig(A22)| ~ 1) on O(1) data: 1e-9 relative to the
# size of the signals leaves several orders of magnitude above rounding (~1e-14).
RTOL = 1e-9
N_STEPS = 6


@st.composite
def model_specs(draw):
    """Keyword arguments of ``random_model``: every dimension, with or without faults."""
    p = draw(st.integers(1, 4))
    return {
        "seed": draw(st.integers(0, 2**31 - 1)),
        "q": draw(st.integers(1, 4)),
        "r": draw(st.integers(1, 4)),
        "n_alg": draw(st.integers(1, 3)),
        "m": draw(st.integers(0, 2)),
        "p": p,
        "n_a": draw(st.integers(0, 2)),
        "n_s": draw(st.integers(0, min(p, 2))),
        "feedthrough": draw(st.booleans()),
    }


def shared_algebraic_blocks(model: DescriptorTSModel) -> DescriptorTSModel:
    """The same model with ``A12``, ``A22`` and ``C2`` of rule 1 given to every rule.

    With those blocks rule-independent, eliminating ``Z2`` per rule and blending (13) is
    the same as blending (1) and eliminating: every remaining term is linear in mu.
    """
    r = model.r
    A = np.array(model.A)
    C = np.array(model.C)
    A[:, :r, r:] = A[0, :r, r:]
    A[:, r:, r:] = A[0, r:, r:]
    C[:, :, r:] = C[0, :, r:]
    return DescriptorTSModel.from_matrices(
        model.E, A, model.B, C, Fa=model.Fa, Fs=model.Fs, D=model.D, Da=model.Da
    )


def direct_trajectory(model, weights, u, fa, fs, z1_0):
    """Eq. (1) solved step by step; also checks the residual of every equation of (1)."""
    r = model.r
    z = np.concatenate([z1_0, np.zeros(model.n - model.r)])
    Z1, Z2, Y = [z1_0], [], []
    for k in range(weights.shape[0]):
        mu = weights[k]
        zc, z1_next = model.step(mu, z, u[k], fa[k], fs[k])
        # Residual of E z[k+1] = A z[k] + B u[k] + Fa fa[k] with the blended matrices.
        rhs = blend(mu, model.A) @ zc + blend(mu, model.B) @ u[k] + blend(mu, model.Fa) @ fa[k]
        scale = 1.0 + np.abs(rhs).max() + np.abs(zc).max()
        np.testing.assert_allclose(rhs[r:], 0.0, atol=RTOL * scale)
        np.testing.assert_allclose(rhs[:r], z1_next, atol=RTOL * scale)
        np.testing.assert_array_equal(zc[:r], Z1[-1])
        Y.append(model.output(mu, zc, u[k], fa[k], fs[k]))
        Z2.append(zc[r:])
        Z1.append(z1_next)
        z = np.concatenate([z1_next, np.zeros(model.n - r)])
    return np.array(Z1), np.array(Z2), np.array(Y)


def reduced_trajectory(red, weights, u, fa, fs, z1_0):
    """Eq. (13): the blended per-rule reduced model (11)."""
    Z1, Z2, Y = [z1_0], [], []
    for k in range(weights.shape[0]):
        mu, z1 = weights[k], Z1[-1]
        f = np.concatenate([fa[k], fs[k]])
        Z2.append(blend(mu, red.M) @ z1 + blend(mu, red.N) @ u[k] + blend(mu, red.P) @ f)
        Y.append(blend(mu, red.T) @ z1 + blend(mu, red.U) @ u[k] + blend(mu, red.V) @ f)
        Z1.append(blend(mu, red.Q) @ z1 + blend(mu, red.R) @ u[k] + blend(mu, red.S) @ f)
    return np.array(Z1), np.array(Z2), np.array(Y)


def augmented_trajectory(aug, weights, u, f, z1_0):
    """Eq. (15) with X1 = [Z1; f] for a constant fault vector f."""
    X1 = [np.concatenate([z1_0, f])]
    X2, Y = [], []
    for k in range(weights.shape[0]):
        mu, x1 = weights[k], X1[-1]
        X2.append(blend(mu, aug.Mt) @ x1 + blend(mu, aug.N) @ u[k])
        Y.append(blend(mu, aug.Tt) @ x1 + blend(mu, aug.U) @ u[k])
        X1.append(blend(mu, aug.Qt) @ x1 + blend(mu, aug.Rt) @ u[k])
    return np.array(X1), np.array(X2), np.array(Y)


def signals(model, rng, *, vertex: bool, constant_fault: bool = False):
    """Weights, inputs, faults and an initial Z1 for ``N_STEPS`` steps."""
    q = model.q
    if vertex:
        weights = np.eye(q)[rng.integers(0, q, size=N_STEPS)]
    else:
        weights = rng.dirichlet(np.ones(q), size=N_STEPS)
    u = rng.normal(size=(N_STEPS, model.m))
    if constant_fault:
        fa = np.repeat(rng.normal(size=(1, model.n_a)), N_STEPS, axis=0)
        fs = np.repeat(rng.normal(size=(1, model.n_s)), N_STEPS, axis=0)
    else:
        fa = rng.normal(size=(N_STEPS, model.n_a))
        fs = rng.normal(size=(N_STEPS, model.n_s))
    return weights, u, fa, fs, rng.normal(size=model.r)


def assert_same(actual, expected):
    scale = 1.0 + np.abs(expected).max(initial=0.0)
    np.testing.assert_allclose(actual, expected, rtol=0.0, atol=RTOL * scale)


# ----------------------------------------------------------------- reduced model (11)
@SETTINGS
@given(spec=model_specs())
def test_reduced_model_reproduces_direct_solve_at_rule_vertices(spec):
    """Each sub-model (4) in its second equivalent form (6)-(11): exact, any model."""
    model = random_model(**spec)
    rng = np.random.default_rng(spec["seed"] + 1)
    weights, u, fa, fs, z1_0 = signals(model, rng, vertex=True)
    direct = direct_trajectory(model, weights, u, fa, fs, z1_0)
    reduced = reduced_trajectory(decompose(model), weights, u, fa, fs, z1_0)
    for got, want in zip(reduced, direct, strict=True):
        assert_same(got, want)


@SETTINGS
@given(spec=model_specs())
def test_reduced_model_reproduces_direct_solve_with_shared_algebraic_blocks(spec):
    """Interior weights: exact when A12, A22, C2 do not depend on the rule (the robot)."""
    model = shared_algebraic_blocks(random_model(**spec))
    assert all(c.ok for c in check_blending_exact(model))
    rng = np.random.default_rng(spec["seed"] + 2)
    weights, u, fa, fs, z1_0 = signals(model, rng, vertex=False)
    direct = direct_trajectory(model, weights, u, fa, fs, z1_0)
    reduced = reduced_trajectory(decompose(model), weights, u, fa, fs, z1_0)
    for got, want in zip(reduced, direct, strict=True):
        assert_same(got, want)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_rule_dependent_algebraic_blocks_are_flagged_and_really_inexact(seed):
    """Eq. (13) blends per-rule eliminations (M_i = -A22_i^-1 A21_i), eq. (1) blends and
    then eliminates; with A12, A22, C2 drawn per rule they differ between the vertices.
    check_blending_exact says so, and the difference is real (not a false alarm)."""
    model = random_model(seed, q=2)
    checks = check_blending_exact(model)
    assert [c.ok for c in checks] == [True, False]  # rule 1 is the reference
    rng = np.random.default_rng(seed)
    weights, u, fa, fs, z1_0 = signals(model, rng, vertex=False)
    direct = direct_trajectory(model, weights, u, fa, fs, z1_0)
    reduced = reduced_trajectory(decompose(model), weights, u, fa, fs, z1_0)
    gap = max(np.abs(got - want).max() for got, want in zip(reduced, direct, strict=True))
    assert gap > 1e-3


def test_reduced_model_against_formulas_of_eq_8_10_and_12():
    """Per rule, written out with explicit inverses (eq. 8, 10, 12), feed-through on."""
    model = random_model(7, q=3, r=3, n_alg=2, m=2, p=3, n_a=2, n_s=1, feedthrough=True)
    red = decompose(model)
    r, na = model.r, model.n_a
    for i in range(model.q):
        A, B, C, Fa = model.A[i], model.B[i], model.C[i], model.Fa[i]
        inv = np.linalg.inv(A[r:, r:])
        M, N, Pa = -inv @ A[r:, :r], -inv @ B[r:], -inv @ Fa[r:]
        expect = {
            "Q": A[:r, :r] + A[:r, r:] @ M,
            "R": B[:r] + A[:r, r:] @ N,
            "S": np.hstack([Fa[:r] + A[:r, r:] @ Pa, np.zeros((r, model.n_s))]),
            "M": M,
            "N": N,
            "P": np.hstack([Pa, np.zeros((model.n - r, model.n_s))]),
            "T": C[:, :r] + C[:, r:] @ M,
            "U": model.D[i] + C[:, r:] @ N,
            "V": np.hstack([model.Da[i] + C[:, r:] @ Pa, model.Fs[i]]),
        }
        for name, want in expect.items():
            assert_same(getattr(red, name)[i], want)
        # The actuator-only blocks Sa, Pa, Va of eq. (10) are the first n_a columns.
        assert_same(red.S[i, :, :na], expect["S"][:, :na])


# --------------------------------------------------------------- augmented model (16)
@SETTINGS
@given(spec=model_specs())
def test_augmented_model_reproduces_trajectory_for_constant_faults(spec):
    model = shared_algebraic_blocks(random_model(**spec))
    rng = np.random.default_rng(spec["seed"] + 3)
    vertex = bool(rng.integers(0, 2))
    weights, u, fa, fs, z1_0 = signals(model, rng, vertex=vertex, constant_fault=True)
    Z1, Z2, Y = direct_trajectory(model, weights, u, fa, fs, z1_0)
    f = np.concatenate([fa[0], fs[0]])
    X1, X2, Ya = augmented_trajectory(augmented_model(model), weights, u, f, z1_0)
    r = model.r
    assert_same(X1[:, :r], Z1)
    assert_same(X1[:, r:], np.repeat(f[None], N_STEPS + 1, axis=0))  # f[k+1] = f[k] (14)
    assert_same(X2, Z2)
    assert_same(Ya, Y)


@SETTINGS
@given(spec=model_specs())
def test_augmented_structure_and_shapes(spec):
    model = random_model(**spec)
    red = decompose(model)
    aug = augmented_model(model)
    q, r, n2, m, p, nf = model.q, model.r, model.n - model.r, model.m, model.p, model.n_f
    n1 = r + nf
    assert (aug.q, aug.n1, aug.m, aug.p, aug.r, aug.n_f) == (q, n1, m, p, r, nf)
    shapes = {
        "Qt": (q, n1, n1), "Rt": (q, n1, m), "Mt": (q, n2, n1),
        "N": (q, n2, m), "Tt": (q, p, n1), "U": (q, p, m),
    }
    for name, shape in shapes.items():
        assert getattr(aug, name).shape == shape, name
    red_shapes = {
        "Q": (q, r, r), "R": (q, r, m), "S": (q, r, nf), "M": (q, n2, r), "N": (q, n2, m),
        "P": (q, n2, nf), "T": (q, p, r), "U": (q, p, m), "V": (q, p, nf),
    }
    for name, shape in red_shapes.items():
        assert getattr(red, name).shape == shape, name
    # Qt = [[Q, S], [0, I]], Rt = [R; 0], Mt = [M, P], Tt = [T, V] (eq. 16), exactly.
    np.testing.assert_array_equal(aug.Qt[:, :r, :r], red.Q)
    np.testing.assert_array_equal(aug.Qt[:, :r, r:], red.S)
    np.testing.assert_array_equal(aug.Qt[:, r:, :r], 0.0)
    np.testing.assert_array_equal(aug.Qt[:, r:, r:], np.broadcast_to(np.eye(nf), (q, nf, nf)))
    np.testing.assert_array_equal(aug.Rt[:, :r], red.R)
    np.testing.assert_array_equal(aug.Rt[:, r:], 0.0)
    np.testing.assert_array_equal(aug.Mt, np.concatenate([red.M, red.P], axis=2))
    np.testing.assert_array_equal(aug.Tt, np.concatenate([red.T, red.V], axis=2))
    np.testing.assert_array_equal(aug.N, red.N)
    np.testing.assert_array_equal(aug.U, red.U)
    # Sensor faults do not enter the dynamics: the last n_s columns of S and P are zero.
    np.testing.assert_array_equal(red.S[:, :, model.n_a :], 0.0)
    np.testing.assert_array_equal(red.P[:, :, model.n_a :], 0.0)
    np.testing.assert_array_equal(red.V[:, :, model.n_a :], model.Fs)


def match_eigenvalues(got, want, tol):
    """Greedy one-to-one matching of two eigenvalue lists (multisets) within ``tol``."""
    rest = list(got)
    assert len(rest) == len(want)
    for z in want:
        k = int(np.argmin([abs(z - w) for w in rest]))
        assert abs(z - rest[k]) <= tol, (z, rest[k], got, want)
        rest.pop(k)


@SETTINGS
@given(spec=model_specs())
def test_augmentation_adds_n_f_unit_eigenvalues(spec):
    model = random_model(**spec)
    red = decompose(model)
    aug = augmented_model(model)
    for i in range(model.q):
        want = np.concatenate([np.linalg.eigvals(red.Q[i]), np.ones(model.n_f)])
        # Block triangular: the spectra are computed from the same numbers, so they agree
        # to rounding; 1e-8 allows for the conditioning of a random Q's eigenvalues.
        match_eigenvalues(np.linalg.eigvals(aug.Qt[i]), want, tol=1e-8)


@SETTINGS
@given(q=st.integers(1, 5), a=st.integers(1, 4), b=st.integers(0, 3), seed=st.integers(0, 999))
def test_pairwise_difference_is_antisymmetric(q, a, b, seed):
    K = np.random.default_rng(seed).normal(size=(q, a, b))
    d = pairwise_difference(K)
    assert d.shape == (q, q, a, b)
    for i in range(q):
        for j in range(q):
            np.testing.assert_array_equal(d[i, j], K[i] - K[j])
    np.testing.assert_array_equal(d, -np.swapaxes(d, 0, 1))
    np.testing.assert_array_equal(d[np.arange(q), np.arange(q)], 0.0)
