"""What every LMI family shares: decision variables, the block index grid, the registry
entry, the assembly with or without the Tanaka-Wang relaxation, and the affine map.

Every family's blocks are written once, in numpy, as a function of the decision matrices.
They are affine in the decisions, so the solver's constraint ``vec(blocks) = F x + g`` is
obtained by evaluating that function at the basis vectors of the decision space
(:func:`affine_map`); the same function evaluated at the solution is the verification.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from observer.decomposition import AugmentedModel

if TYPE_CHECKING:  # scipy.sparse is imported when a map is built, not with the package
    import scipy.sparse as sp

__all__ = [
    "BlockIndex",
    "LmiFamily",
    "Var",
    "affine_map",
    "assemble",
    "block_matrix",
    "bounded_real",
    "disturbance_rows",
    "every_rule",
    "index_grid",
    "outputs_common",
    "pairs_only",
    "unpack",
    "varying_columns",
]

#: Rule indices ``(i, j, h)`` of the blocks, three equally long integer arrays.
BlockIndex = tuple[np.ndarray, np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Var:
    """One decision matrix (or stack of matrices); symmetric ones store the upper triangle."""

    name: str
    shape: tuple[int, ...]
    symmetric: bool

    @property
    def size(self) -> int:
        """Number of scalar decisions."""
        if self.symmetric:
            k = self.shape[-1]
            return int(np.prod(self.shape[:-2], dtype=int)) * k * (k + 1) // 2
        return int(np.prod(self.shape, dtype=int))

    def from_vector(self, x: np.ndarray) -> np.ndarray:
        """The matrix whose free entries are ``x``."""
        if not self.symmetric:
            return x.reshape(self.shape)
        k = self.shape[-1]
        iu, eye = _triangle(k)
        lead = int(np.prod(self.shape[:-2], dtype=int))
        out = np.zeros((lead, k, k))
        out[:, iu[0], iu[1]] = x.reshape(lead, -1)
        out = out + np.swapaxes(out, -1, -2) - out * eye
        return out.reshape(self.shape)


@functools.lru_cache(maxsize=64)
def _triangle(k: int) -> tuple[tuple[np.ndarray, np.ndarray], np.ndarray]:
    """``np.triu_indices(k)`` and ``np.eye(k)``, made once per size (an affine map unpacks
    the decision vector once per decision; the arrays are never written to)."""
    return np.triu_indices(k), np.eye(k)


def unpack(variables: list[Var], x: np.ndarray) -> dict[str, np.ndarray]:
    """Split the decision vector ``x`` into named matrices."""
    out, offset = {}, 0
    for v in variables:
        out[v.name] = v.from_vector(x[offset : offset + v.size])
        offset += v.size
    return out


@dataclass(frozen=True)
class LmiFamily:
    """One LMI family: its variables, its blocks and the rule indices they run over.

    Attributes
    ----------
    name : str
        The method name (:data:`observer.vocabulary.METHODS`).
    variables : callable ``(aug, data) -> list[Var]``
    blocks : callable ``(aug, beta, values, index, data) -> ndarray (K, s, s)``
        The blocks for the index triples, without relaxation.
    outer : callable ``(aug, data) -> int``
        How many values the first index ``i`` takes (``1``: pairs ``(j, h)`` only).
    lyapunov : tuple of str
        Names of the Lyapunov matrices, asked ``>= I`` (normalisation).
    attenuation : str or None
        Name of the ``kappa^2`` variable of the bounded-real families.
    collapse_h : bool
        Keep one block per ``(i, j)`` when no block depends on ``h`` (``Tt``, ``U``
        common; :func:`index_grid`).  The triple-sum families do (``q^3 -> q^2``); the
        pair families keep their ``q^2`` blocks, which are cheap, so that their answers
        stay the solver's answers on the full set.
    reductions : callable ``(aug, data) -> dict`` or None
        Extra ``data`` that removes exactly redundant parts of the blocks for the solver
        (the verification assembles the blocks without it).
    disturbance : callable ``(aug, data) -> ndarray of int`` or None
        Bounded-real families whose blocks of one ``(j, h)`` share all but the
        disturbance's coupling: the positions of the disturbance rows in a block (with the
        solver's ``data``), for the exact lift of :mod:`observer.lmi.lift`.
    """

    name: str
    variables: Callable[[AugmentedModel, Mapping], list[Var]]
    blocks: Callable[[AugmentedModel, float, Mapping, BlockIndex, Mapping], np.ndarray]
    outer: Callable[[AugmentedModel, Mapping], int]
    lyapunov: tuple[str, ...] = ("P",)
    attenuation: str | None = None
    collapse_h: bool = True
    reductions: Callable[[AugmentedModel, Mapping], dict] | None = None
    disturbance: Callable[[AugmentedModel, Mapping], np.ndarray] | None = None


def outputs_common(aug: AugmentedModel) -> bool:
    """``Tt_h`` and ``U_h`` identical in every rule (every model with ``C2 = 0`` and
    rule-independent ``C1``, ``D``): no block then depends on ``h``."""
    return all(bool(np.array_equal(M, np.broadcast_to(M[0], M.shape))) for M in (aug.Tt, aug.U))


def index_grid(q: int, relaxation: str, outer: int = 1, *, h_common: bool = False
               ) -> BlockIndex:
    """Indices (i, j, h) of the blocks; Tanaka-Wang keeps j <= h.

    ``h_common``: the blocks do not depend on ``h`` (:func:`outputs_common`), so the
    ``(i, j, h)`` blocks are ``q`` copies of the ``(i, j, j)`` ones and only those are
    kept: ``q^3 -> q^2`` (``q^2 -> q`` for pairs) exactly.  Under Tanaka-Wang the kept
    ``Gamma_jj`` then imply every ``Gamma_jh + Gamma_hj``, so the set is the same.
    """
    if h_common:
        ii, jj = (a.ravel() for a in np.meshgrid(np.arange(outer), np.arange(q),
                                                 indexing="ij"))
        return ii, jj, jj.copy()
    ii, jj, hh = (a.ravel() for a in np.meshgrid(np.arange(outer), np.arange(q),
                                                 np.arange(q), indexing="ij"))
    if relaxation == "tanaka-wang":
        keep = jj <= hh
        ii, jj, hh = ii[keep], jj[keep], hh[keep]
    return ii, jj, hh


def assemble(family: LmiFamily, aug: AugmentedModel, beta: float, values: Mapping,
             relaxation: str, data: Mapping, index: BlockIndex | None = None) -> np.ndarray:
    """Every block of ``family`` at ``values``; Tanaka-Wang adds ``Gamma_jh + Gamma_hj``."""
    if relaxation not in ("none", "tanaka-wang"):
        raise ValueError(f"relaxation: must be 'none' or 'tanaka-wang', got {relaxation!r}")
    if index is None:
        index = index_grid(aug.q, relaxation, family.outer(aug, data))
    blocks = family.blocks(aug, beta, values, index, data)
    if relaxation == "tanaka-wang":
        ii, jj, hh = index
        off = jj < hh
        swapped = family.blocks(aug, beta, values, (ii[off], hh[off], jj[off]), data)
        blocks = blocks.copy()
        blocks[off] = blocks[off] + swapped
    return blocks


def affine_map(evaluate: Callable[[dict[str, np.ndarray]], np.ndarray],
               variables: list[Var]) -> tuple[sp.csr_matrix, np.ndarray, tuple[int, ...]]:
    """``vec(evaluate(x)) = F x + g`` by evaluating the blocks at the basis vectors."""
    import scipy.sparse as sp

    nx = sum(v.size for v in variables)
    zero = np.zeros(nx)
    g_blocks = evaluate(unpack(variables, zero))
    g = g_blocks.ravel()
    rows, cols, vals = [], [], []
    for k in range(nx):
        e = zero.copy()
        e[k] = 1.0
        col = evaluate(unpack(variables, e)).ravel() - g
        nz = np.flatnonzero(col)
        rows.append(nz)
        cols.append(np.full(nz.size, k))
        vals.append(col[nz])
    F = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(g.size, nx),
    )
    return F, g, g_blocks.shape


def varying_columns(*stacks: np.ndarray) -> np.ndarray:
    """Columns (last axis) in which the stacked matrices ``(k, rows, cols)`` are not all
    equal: a boolean mask over the columns."""
    M = np.concatenate(stacks)
    return np.any(M != M[:1], axis=(0, 1))


def block_matrix(rows: list[list[np.ndarray]]) -> np.ndarray:
    """Stack ``(K, a, b)`` arrays laid out as a block matrix into ``(K, s, s)``."""
    return np.concatenate([np.concatenate(row, axis=2) for row in rows], axis=1)


def bounded_real(P: np.ndarray, A: np.ndarray, G: np.ndarray, kappa2: float, beta: float,
                 Cz: np.ndarray | None = None) -> np.ndarray:
    """The bounded-real-lemma blocks of ``e+ = psi e + Gamma w`` (one per stack entry).

    With ``A = P psi`` (K, n1, n1), ``G = P Gamma`` (K, n1, nw) and the performance output
    ``z = Cz e`` (nz, n1)::

        [[-b^2 P, 0,           A',  Cz'],
         [ 0,     -kappa^2 I,  G',  0  ],
         [ A,     G,           -P,  0  ],
         [ Cz,    0,           0,   -I ]]  < 0

    is, by a Schur complement on the last two block rows, ``V+ - b^2 V + |z|^2 <
    kappa^2 |w|^2`` for ``V = e' P e`` (docs/method.md section 7, ``l2``, ``noise``,
    ``robust``).  Without ``Cz`` the last block row and column are absent (``l2``).

    Parameters
    ----------
    P : ndarray (n1, n1)
        The Lyapunov matrix.
    A : ndarray (K, n1, n1)
        ``P psi`` for each block.
    G : ndarray (K, n1, nw)
        ``P Gamma``: the disturbance's input matrix times ``P``.
    kappa2 : float
        ``kappa^2`` (a decision).
    beta : float
        Decay rate ``b``.
    Cz : ndarray (nz, n1), optional
        The performance output.

    Returns
    -------
    ndarray (K, s, s)
        ``s = 2 n1 + nw (+ nz)``; affine in ``P, A, G, kappa2``.
    """
    n1, K, nw = P.shape[0], A.shape[0], G.shape[2]
    negP = np.broadcast_to(-P, (K, n1, n1))
    z = np.zeros
    rows = [
        [beta**2 * negP, z((K, n1, nw)), np.swapaxes(A, 1, 2)],
        [z((K, nw, n1)), np.broadcast_to(-kappa2 * np.eye(nw), (K, nw, nw)),
         np.swapaxes(G, 1, 2)],
        [A, G, negP],
    ]
    if Cz is not None:
        nz = Cz.shape[0]
        Czb = np.broadcast_to(Cz, (K, nz, n1))
        rows[0].append(np.swapaxes(Czb, 1, 2))
        rows[1].append(z((K, nw, nz)))
        rows[2].append(z((K, n1, nz)))
        rows.append([Czb, z((K, nz, nw)), z((K, nz, n1)),
                     np.broadcast_to(-np.eye(nz), (K, nz, nz))])
    return block_matrix(rows)


def disturbance_rows(aug: AugmentedModel, width: int, data: Mapping) -> np.ndarray:
    """The rows ``n1 .. n1 + nw`` of ``w`` in a :func:`bounded_real` block whose
    disturbance has ``width`` entries, or those ``data["w_columns"]`` keeps."""
    kept = data.get("w_columns")
    return aug.n1 + np.arange(width if kept is None else len(kept))


def pairs_only(aug: AugmentedModel, data: Mapping) -> int:
    """``outer`` of the families whose blocks run over ``(j, h)`` only."""
    return 1


def every_rule(aug: AugmentedModel, data: Mapping) -> int:
    """``outer`` of the families whose blocks run over ``(i, j, h)``."""
    return aug.q
