"""An exact lift of bounded-real blocks that share their principal part (fewer, smaller cones).

The ``l2`` and ``robust`` blocks of one pair ``(j, h)`` differ only in the disturbance's
coupling: with the block's rows split into ``c`` (the error, its successor and the
performance output) and ``w`` (the disturbance), every block ``k`` of group ``g`` is::

    B_k = [[Q_g, H_k], [H_k', D_g]]          Q_g, D_g common to the group

(``D_g = -kappa^2 I``; ``H_k`` nonzero only on the rows ``r`` of ``c``, the successor's).
By Schur complements, ``B_k <= -m I`` for every ``k`` of the group holds if and only if
there is a symmetric ``X_g`` (``|r| x |r|``) with::

    (a)  Q_g + m I + [X_g on the rows r] <= 0                    one per group, size |c|
    (b)  [[X_g, H_k], [H_k', -D_g - m I]] >= 0                   one per block, |r| + |w|

(if: the Schur complement of (b) bounds ``H_k (-D_g - m I)^-1 H_k'`` by ``X_g``, and (a)
with it is the Schur form of ``B_k + m I <= 0``; only if: ``X_g`` = the Schur complement
of ``Q_g + m I`` onto ``r`` satisfies (a), and (b) by the Schur form of every ``B_k``).
So the projection of the lifted feasible set onto the original decisions is the original
feasible set with the same margin ``m``: the optimum is the same, only the cones differ
(for ``q = 8`` rules: ``q^2`` cones of size ``|c|`` and ``q^3`` of size ``|r| + |w|``
instead of ``q^3`` of size ``|c| + |w|``).  The lift is derived from the affine map of
the assembled blocks and applies only where the map shows the common parts to be equal
entry for entry; a returned point is verified on the original blocks as always
(docs/method.md section 7, "Exact reductions").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["Lift", "lift_common_principal", "svec_cost"]

#: ``vec(blocks) = F z + g`` and the blocks' shape.
Affine = tuple[sp.csr_matrix, np.ndarray, tuple[int, int, int]]


@dataclass(frozen=True)
class Lift:
    """The lifted constraints, affine in ``z = [x; y]`` (``x`` the original decisions,
    ``y`` the upper triangles of the ``X_g``).

    Attributes
    ----------
    common : tuple (F, g, shape)
        ``vec(a) = F z + g``, ``a`` of shape ``(G, |c|, |c|)``: ask ``a <= -m I``.
    coupling : tuple (F, g, shape)
        ``vec(b) = F z + g``, ``b`` of shape ``(K, |r| + |w|, |r| + |w|)``: ask
        ``b >= diag(0, m I_w)``.
    n_aux : int
        Length of ``y``.
    n_coupled : int
        ``|r|``: rows of ``X_g``, the size of the identity-free part of ``coupling``.
    """

    common: Affine
    coupling: Affine
    n_aux: int
    n_coupled: int


def _entries(k: np.ndarray, rows: np.ndarray, cols: np.ndarray, s: int) -> np.ndarray:
    """Row numbers of ``vec(blocks)`` (C order) of the entries ``(k, rows x cols)``."""
    return (k[:, None, None] * s * s + rows[None, :, None] * s + cols[None, None, :]).ravel()


def _same_in_group(F: sp.csr_matrix, g: np.ndarray, rep: np.ndarray, pos: np.ndarray,
                   s: int) -> bool:
    """The entries ``pos x pos`` of every block equal those of its group's first block."""
    every, first = _entries(np.arange(rep.size), pos, pos, s), _entries(rep, pos, pos, s)
    return (F[every] != F[first]).nnz == 0 and np.array_equal(g[every], g[first])


def _triangle_index(n: int) -> np.ndarray:
    """``(n, n)`` map from an entry to its place in the upper-triangle vector."""
    tri = np.zeros((n, n), dtype=int)
    tri[np.triu_indices(n)] = np.arange(n * (n + 1) // 2)
    return np.maximum(tri, tri.T)


def svec_cost(sizes: np.ndarray) -> float:
    """``sum (s (s + 1) / 2)^3``: the interior-point cost of PSD cones of these sizes
    (a dense factorisation of each cone's scaling), for comparing formulations."""
    sizes = np.asarray(sizes, dtype=float)
    return float(np.sum((sizes * (sizes + 1) / 2) ** 3))


def lift_common_principal(F: sp.csr_matrix, g: np.ndarray, shape: tuple[int, int, int],
                          group: np.ndarray, w: np.ndarray) -> Lift | None:
    """The lift of the module docstring for blocks ``vec(B) = F x + g`` of ``shape``.

    Parameters
    ----------
    F, g, shape
        The affine map of the blocks (:func:`observer.lmi.core.affine_map`).
    group : ndarray of int (K,)
        Group of each block (blocks that should share ``Q`` and ``D``).
    w : ndarray of int
        Positions of the disturbance rows in a block.

    Returns
    -------
    Lift or None
        None when the map shows a group whose ``Q`` or ``D`` differ between blocks, or no
        coupling at all: then the blocks are to be used as they are.
    """
    K, s, _ = shape
    F = sp.csr_matrix(F)
    c = np.setdiff1d(np.arange(s), w)
    _, first, inverse = np.unique(group, return_index=True, return_inverse=True)
    rep = first[inverse]
    if not (_same_in_group(F, g, rep, c, s) and _same_in_group(F, g, rep, w, s)):
        return None
    coupled = _entries(np.arange(K), c, w, s)
    used = np.zeros(F.shape[0], dtype=bool)
    used[F.nonzero()[0]] = True
    used |= g != 0
    r_in_c = np.flatnonzero(used[coupled].reshape(K, c.size, w.size).any(axis=(0, 2)))
    if r_in_c.size == 0:
        return None
    r, nr, G = c[r_in_c], r_in_c.size, first.size
    n_tri, tri = nr * (nr + 1) // 2, _triangle_index(nr)
    n_aux = G * n_tri
    common = _common_part(F, g, first, c, r_in_c, tri, n_tri, s, n_aux)
    coupling = _coupling_part(F, g, inverse, r, w, tri, n_tri, s, n_aux)
    return Lift(common, coupling, n_aux, nr)


def _common_part(F: sp.csr_matrix, g: np.ndarray, first: np.ndarray, c: np.ndarray,
                 r_in_c: np.ndarray, tri: np.ndarray, n_tri: int, s: int,
                 n_aux: int) -> Affine:
    """(a): ``Q_g + [X_g on r]`` for each group, affine in ``[x; y]``."""
    G, sc = first.size, c.size
    rows = _entries(first, c, c, s)
    at = _entries(np.arange(G), r_in_c, r_in_c, sc)
    aux = (np.arange(G)[:, None, None] * n_tri + tri[None]).ravel()
    E = sp.csr_matrix((np.ones(at.size), (at, aux)), shape=(G * sc * sc, n_aux))
    return sp.hstack([F[rows], E], format="csr"), g[rows].copy(), (G, sc, sc)


def _coupling_part(F: sp.csr_matrix, g: np.ndarray, inverse: np.ndarray, r: np.ndarray,
                   w: np.ndarray, tri: np.ndarray, n_tri: int, s: int, n_aux: int) -> Affine:
    """(b): ``[[X_g, H_k], [H_k', -D_g]]`` for each block, affine in ``[x; y]``."""
    K, nr, nw = inverse.size, r.size, w.size
    sb = nr + nw
    src = np.full((K, sb, sb), -1)
    sign = np.ones((K, sb, sb))
    k = np.arange(K)
    src[:, :nr, nr:] = _entries(k, r, w, s).reshape(K, nr, nw)
    src[:, nr:, :nr] = _entries(k, w, r, s).reshape(K, nw, nr)
    src[:, nr:, nr:] = _entries(k, w, w, s).reshape(K, nw, nw)
    sign[:, nr:, nr:] = -1.0
    src, sign = src.ravel(), sign.ravel()
    at = np.flatnonzero(src >= 0)
    pick = sp.csr_matrix((sign[at], (at, np.arange(at.size))), shape=(K * sb * sb, at.size))
    Fx = pick @ F[src[at]]
    gb = np.zeros(K * sb * sb)
    gb[at] = sign[at] * g[src[at]]
    xat = _entries(k, np.arange(nr), np.arange(nr), sb)
    aux = (inverse[:, None, None] * n_tri + tri[None]).ravel()
    E = sp.csr_matrix((np.ones(xat.size), (xat, aux)), shape=(K * sb * sb, n_aux))
    return sp.hstack([Fx, E], format="csr"), gb, (K, sb, sb)
