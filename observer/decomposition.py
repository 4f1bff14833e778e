"""Separation of differential and algebraic parts, and fault augmentation.

Implements eq. (7)-(12) (elimination of the algebraic variables) and eq. (14)-(16)
(augmentation of the differential state with piecewise-constant faults) of the paper.
Every function works on the stacked per-rule arrays at once: no Python loop over rules.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from observer.exceptions import ArgumentTypeError, AssumptionError, DimensionError, ModelError
from observer.model import DescriptorTSModel
from observer.validation import real_array

__all__ = [
    "AugmentedModel",
    "ReducedModel",
    "augment",
    "augmented_model",
    "decompose",
    "pairwise_difference",
]


@dataclass(frozen=True, eq=False)
class ReducedModel:
    """The explicit per-rule model of eq. (11), all arrays shaped ``(q, ...)``.

    ``Z1[k+1] = Q Z1 + R u + S f``, ``Z2 = M Z1 + N u + P f``, ``y = T Z1 + U u + V f``
    with ``f = [fa; fs]``.  The actuator-only blocks ``Sa, Pa, Va`` of eq. (10) are the
    first ``n_a`` columns of ``S, P, V``.
    """

    Q: np.ndarray
    R: np.ndarray
    S: np.ndarray
    M: np.ndarray
    N: np.ndarray
    P: np.ndarray
    T: np.ndarray
    U: np.ndarray
    V: np.ndarray


@dataclass(frozen=True, eq=False)
class AugmentedModel:
    """The augmented model of eq. (15)-(16), arrays shaped ``(q, ...)``.

    ``X1 = [Z1; f]`` (dimension ``n1 = r + n_f``), ``X2 = Z2``.

    Attributes
    ----------
    Qt : (q, n1, n1)  ``[[Q, S], [0, I]]``
    Rt : (q, n1, m)   ``[R; 0]``
    Mt : (q, n-r, n1) ``[M, P]``
    N : (q, n-r, m)
    Tt : (q, p, n1)   ``[T, V]``
    U : (q, p, m)
    r, n_f : int
        Differential dimension and number of faults (``X1[:r]`` is ``Z1``, ``X1[r:]`` is ``f``).
    """

    Qt: np.ndarray
    Rt: np.ndarray
    Mt: np.ndarray
    N: np.ndarray
    Tt: np.ndarray
    U: np.ndarray
    r: int
    n_f: int

    def __post_init__(self) -> None:
        """Every array finite, real and of the shapes above; ``ModelError`` otherwise
        (so that no NaN of a hand-built model reaches a solver)."""
        for name in ("Qt", "Rt", "Mt", "N", "Tt", "U"):
            arr = real_array(f"aug.{name}", getattr(self, name), value_error=ModelError,
                             type_error=ModelError)
            if arr.ndim != 3:
                raise DimensionError(f"aug.{name}: expected a (q, rows, cols) stack, got "
                                     f"shape {arr.shape}")
            object.__setattr__(self, name, arr)
        for name in ("r", "n_f"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
                raise ModelError(f"aug.{name}: expected a non-negative integer, got {value!r}")
            object.__setattr__(self, name, int(value))
        self._check_shapes()

    def _check_shapes(self) -> None:
        q, n1 = self.Qt.shape[0], self.Qt.shape[1]
        m, p, n2 = self.Rt.shape[2], self.Tt.shape[1], self.Mt.shape[1]
        expected = {"Qt": (q, n1, n1), "Rt": (q, n1, m), "Mt": (q, n2, n1), "N": (q, n2, m),
                    "Tt": (q, p, n1), "U": (q, p, m)}
        for name, shape in expected.items():
            if getattr(self, name).shape != shape:
                raise DimensionError(f"aug.{name}: expected shape {shape}, got "
                                     f"{getattr(self, name).shape}")
        if q < 1 or p < 1 or self.r + self.n_f != n1:
            raise DimensionError(f"aug: needs q >= 1 rules, p >= 1 outputs and "
                                 f"r + n_f = n1, got q={q}, p={p}, r={self.r}, "
                                 f"n_f={self.n_f}, n1={n1}")

    @property
    def q(self) -> int:
        """Number of rules."""
        return self.Qt.shape[0]

    @property
    def n1(self) -> int:
        """Dimension of the augmented differential state ``X1``."""
        return self.Qt.shape[1]

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.Rt.shape[2]

    @property
    def p(self) -> int:
        """Number of outputs."""
        return self.Tt.shape[1]


def decompose(model: DescriptorTSModel) -> ReducedModel:
    """Eliminate the algebraic variables of every rule (eq. 7-12).

    Parameters
    ----------
    model : DescriptorTSModel

    Returns
    -------
    ReducedModel
        ``M = -A22^-1 A21``, ``N = -A22^-1 B2``, ``Pa = -A22^-1 Fa2`` (eq. 8);
        ``Q = A11 + A12 M``, ``R = B1 + A12 N``, ``Sa = Fa1 + A12 Pa``,
        ``T = C1 + C2 M``, ``U = D + C2 N``, ``Va = Da + C2 Pa`` (eq. 10);
        ``S = [Sa, 0]``, ``P = [Pa, 0]``, ``V = [Va, Fs]`` (eq. 12).

    Raises
    ------
    ArgumentTypeError
        ``model`` is not a :class:`~observer.model.DescriptorTSModel`.
    ModelError
        The elimination overflows (entries so large that a product is inf or NaN).

    References
    ----------
    Eq. (7)-(12) of the seed paper; L. Dai, *Singular Control Systems* (1989), the
    "second equivalent form".
    """
    if not isinstance(model, DescriptorTSModel):
        raise ArgumentTypeError(f"model: expected a DescriptorTSModel, got "
                                f"{type(model).__name__}")
    try:
        with np.errstate(all="ignore"):  # an overflow is refused below, not warned about
            reduced = _eliminate(model)
    except np.linalg.LinAlgError:  # a model built without from_matrices' A22 check
        raise AssumptionError("model: an A22_i is singular; the algebraic variables "
                              "cannot be eliminated (eq. 8)") from None
    for name in ("Q", "R", "S", "M", "N", "P", "T", "U", "V"):
        if not np.isfinite(getattr(reduced, name)).all():
            raise ModelError(f"model: eliminating the algebraic variables (eq. 8-10) "
                             f"overflows in {name}: the entries are too large")
    return reduced


def _eliminate(model: DescriptorTSModel) -> ReducedModel:
    """The arithmetic of :func:`decompose`."""
    r = model.r
    A11, A12 = model.A[:, :r, :r], model.A[:, :r, r:]
    A21, A22 = model.A[:, r:, :r], model.A[:, r:, r:]
    B1, B2 = model.B[:, :r], model.B[:, r:]
    Fa1, Fa2 = model.Fa[:, :r], model.Fa[:, r:]
    C1, C2 = model.C[:, :, :r], model.C[:, :, r:]
    # One batched solve for all right-hand sides of eq. (8).
    rhs = np.concatenate([A21, B2, Fa2], axis=2)
    sol = -np.linalg.solve(A22, rhs)
    M = sol[:, :, :r]
    N = sol[:, :, r : r + model.m]
    Pa = sol[:, :, r + model.m :]
    Q = A11 + A12 @ M
    R = B1 + A12 @ N
    Sa = Fa1 + A12 @ Pa
    T = C1 + C2 @ M
    U = model.D + C2 @ N
    Va = model.Da + C2 @ Pa
    q, ns = model.q, model.n_s
    S = np.concatenate([Sa, np.zeros((q, r, ns))], axis=2)
    P = np.concatenate([Pa, np.zeros((q, model.n - r, ns))], axis=2)
    V = np.concatenate([Va, model.Fs], axis=2)
    return ReducedModel(Q=Q, R=R, S=S, M=M, N=N, P=P, T=T, U=U, V=V)


def augment(reduced: ReducedModel) -> AugmentedModel:
    """Augment the differential state with the faults (eq. 14-16).

    Under Assumption 2 (``f[k+1] = f[k]``) the faults are appended to ``Z1``:
    ``Qt = [[Q, S], [0, I]]``, ``Rt = [R; 0]``, ``Mt = [M, P]``, ``Tt = [T, V]``.

    Parameters
    ----------
    reduced : ReducedModel
        The output of :func:`decompose`.
    """
    if not isinstance(reduced, ReducedModel):
        raise ArgumentTypeError(f"reduced: expected a ReducedModel (from decompose), got "
                                f"{type(reduced).__name__}")
    q, r, _ = reduced.Q.shape
    n_f = reduced.S.shape[2]
    m = reduced.R.shape[2]
    top = np.concatenate([reduced.Q, reduced.S], axis=2)
    bottom = np.concatenate(
        [np.zeros((q, n_f, r)), np.broadcast_to(np.eye(n_f), (q, n_f, n_f))], axis=2
    )
    Qt = np.concatenate([top, bottom], axis=1)
    Rt = np.concatenate([reduced.R, np.zeros((q, n_f, m))], axis=1)
    Mt = np.concatenate([reduced.M, reduced.P], axis=2)
    Tt = np.concatenate([reduced.T, reduced.V], axis=2)
    return AugmentedModel(Qt=Qt, Rt=Rt, Mt=Mt, N=reduced.N, Tt=Tt, U=reduced.U, r=r, n_f=n_f)


def augmented_model(model: DescriptorTSModel) -> AugmentedModel:
    """Shorthand for ``augment(decompose(model))``."""
    return augment(decompose(model))


def pairwise_difference(K: np.ndarray) -> np.ndarray:
    """All differences ``dK[i, j] = K_i - K_j`` of a stack (the notation after eq. 22).

    Parameters
    ----------
    K : ndarray, shape (q, a, b)

    Returns
    -------
    ndarray, shape (q, q, a, b)
    """
    return K[:, None] - K[None, :]

