"""Random well-posed descriptor T-S models for the observer tests (no MuJoCo), and the
shared objects built from them (:func:`estimator_aug`, :func:`estimator_gains`, :func:`blend`)."""

from __future__ import annotations

import numpy as np

from observer import AugmentedModel, DescriptorTSModel, augmented_model


def random_model(
    seed: int,
    *,
    q: int = 2,
    r: int = 3,
    n_alg: int = 2,
    m: int = 1,
    p: int = 3,
    n_a: int = 1,
    n_s: int = 1,
    stable_scale: float = 0.9,
    feedthrough: bool = False,
) -> DescriptorTSModel:
    """A model of eq. (1) with every A22_i well conditioned (|eig(A22)| ~ 1).

    The differential part ``Q_i`` is scaled so that its spectral radius is about
    ``stable_scale`` (so that a decay rate close to it is reachable).
    """
    rng = np.random.default_rng(seed)
    n = r + n_alg
    E = np.diag([1.0] * r + [0.0] * n_alg)
    A = np.empty((q, n, n))
    for i in range(q):
        a = rng.normal(size=(n, n)) * 0.3
        a[r:, r:] = -np.eye(n_alg) + 0.2 * rng.normal(size=(n_alg, n_alg))
        # choose A11 so that Q = A11 + A12 M has the wanted spectral radius
        M = -np.linalg.solve(a[r:, r:], a[r:, :r])
        Q0 = rng.normal(size=(r, r))
        Q0 *= stable_scale / max(np.max(np.abs(np.linalg.eigvals(Q0))), 1e-9)
        a[:r, :r] = Q0 - a[:r, r:] @ M
        A[i] = a
    B = rng.normal(size=(q, n, m))
    C = rng.normal(size=(q, p, n))
    Fa = rng.normal(size=(q, n, n_a)) if n_a else None
    Fs = np.eye(p)[:, :n_s][None].repeat(q, 0) if n_s else None
    D = rng.normal(size=(q, p, m)) * 0.1 if feedthrough else None
    Da = rng.normal(size=(q, p, n_a)) * 0.1 if (feedthrough and n_a) else None
    return DescriptorTSModel.from_matrices(E, A, B, C, Fa=Fa, Fs=Fs, D=D, Da=Da)


def tanh_premise(x1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Two-rule convex weights from the first augmented state (a smooth premise)."""
    w = 0.5 * (1.0 + np.tanh(x1[0]))
    return np.array([1.0 - w, w])


def blend(mu, K):
    """``sum_i mu_i K_i`` for a stack ``K`` of shape (q, a, b)."""
    return np.einsum("i,ijk->jk", mu, K)


def estimator_aug() -> AugmentedModel:
    """2 rules, r = 3, n = 5, m = 2, p = 3, one fault of each kind, with feed-through (so
    that U, and dU in eq. 28, is rule dependent); two rules for :func:`tanh_premise`."""
    return augmented_model(random_model(11, q=2, r=3, n_alg=2, m=2, p=3, n_a=1, n_s=1,
                                        feedthrough=True))


def estimator_gains(aug: AugmentedModel) -> np.ndarray:
    """Small random gains ``(q, n1, p)`` for :func:`estimator_aug` (not designed)."""
    return 0.2 * np.random.default_rng(12).normal(size=(aug.q, aug.n1, aug.p))
