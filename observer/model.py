"""Discrete-time Takagi-Sugeno singular (descriptor) models, eq. (1)-(5) of the paper.

A model with ``q`` rules is

.. math::

    E z_{k+1} = \\sum_i \\mu_i (A_i z_k + B_i u_k + F_{a,i} f_{a,k}),\\qquad
    y_k = \\sum_i \\mu_i (C_i z_k + D_i u_k + D_{a,i} f_{a,k} + F_{s,i} f_{s,k})

with ``E = diag(I_r, 0)`` and every ``A22_i`` invertible.  Per-rule matrices are stored
stacked, with the rule as the first axis: ``A`` has shape ``(q, n, n)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from observer.exceptions import AssumptionError, DimensionError

__all__ = ["DescriptorTSModel"]

#: Largest 2-norm condition number accepted for an ``A22_i`` block.  Past it the
#: elimination of the algebraic variables (eq. 8) loses more than ~6 of 16 digits.
MAX_A22_CONDITION = 1e10


def _common_rule_count(A: np.ndarray, others) -> int:
    """``q`` of ``A``, checked against every other per-rule (3-D) matrix."""
    counts = {A.shape[0]} | {np.shape(v)[0] for v in others
                             if v is not None and np.ndim(v) == 3}
    if len(counts) > 1:
        raise DimensionError(f"mismatched number of rules q across matrices: {sorted(counts)}")
    return A.shape[0]


def _stack(name: str, value, q: int | None) -> np.ndarray:
    """Return ``value`` as a float array of shape (q, a, b); a 2-D matrix is shared by all rules."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 2:
        if q is None:
            arr = arr[None]
        else:
            arr = np.broadcast_to(arr, (q, *arr.shape)).copy()
    elif arr.ndim != 3:
        raise DimensionError(f"{name}: expected a matrix or a stack of per-rule matrices, "
                             f"got an array with {arr.ndim} dimension(s)")
    if not np.all(np.isfinite(arr)):
        raise DimensionError(f"{name}: contains NaN or infinite entries")
    return arr


@dataclass(frozen=True, eq=False)
class DescriptorTSModel:
    """A discrete-time T-S singular model with actuator and sensor faults (eq. 1).

    Build it with :meth:`from_matrices`, which accepts a shared 2-D matrix or a stack of
    per-rule matrices for each argument and validates everything.

    Attributes
    ----------
    E : ndarray, shape (n, n)
        ``diag(I_r, 0)`` (eq. 2).
    A : ndarray, shape (q, n, n)
    B : ndarray, shape (q, n, m)
    C : ndarray, shape (q, p, n)
    D : ndarray, shape (q, p, m)
    Fa : ndarray, shape (q, n, n_a)
        Actuator-fault distribution in the dynamics.
    Da : ndarray, shape (q, p, n_a)
        Actuator-fault feed-through to the outputs.
    Fs : ndarray, shape (q, p, n_s)
        Sensor-fault distribution.
    state_names, input_names, output_names, fault_names : tuple of str
        Labels; ``fault_names`` lists actuator faults first, then sensor faults, the
        order of ``f = [fa; fs]`` in eq. (12).
    sample_time : float or None
        Sampling period ``T`` in seconds, when the model is a discretisation.
    """

    E: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Fa: np.ndarray
    Da: np.ndarray
    Fs: np.ndarray
    state_names: tuple[str, ...] = field(default=())
    input_names: tuple[str, ...] = field(default=())
    output_names: tuple[str, ...] = field(default=())
    fault_names: tuple[str, ...] = field(default=())
    sample_time: float | None = None

    # ------------------------------------------------------------------ build
    @classmethod
    def from_matrices(
        cls,
        E,
        A,
        B,
        C,
        Fa=None,
        Fs=None,
        D=None,
        Da=None,
        *,
        state_names: Sequence[str] | None = None,
        input_names: Sequence[str] | None = None,
        output_names: Sequence[str] | None = None,
        fault_names: Sequence[str] | None = None,
        sample_time: float | None = None,
        max_a22_condition: float = MAX_A22_CONDITION,
    ) -> DescriptorTSModel:
        """Validate and build a model.

        Parameters
        ----------
        E : array_like, shape (n, n)
            Must equal ``diag(I_r, 0)`` with ``0 < r < n``.
        A, B, C : array_like
            Per-rule ``(q, n, n)``, ``(q, n, m)``, ``(q, p, n)`` or shared 2-D matrices.
        Fa, Fs : array_like, optional
            Fault matrices ``(q, n, n_a)`` and ``(q, p, n_s)``; ``None`` means no fault of
            that kind.
        D, Da : array_like, optional
            Feed-through matrices; zero by default.
        max_a22_condition : float
            Largest accepted condition number of each ``A22_i``.

        Raises
        ------
        DimensionError
            Shapes do not agree, or the rule counts differ.
        AssumptionError
            ``E`` is not ``diag(I_r, 0)``, or an ``A22_i`` is singular or ill conditioned.
        """
        A_arr = _stack("A", A, None)
        q = _common_rule_count(A_arr, (B, C, Fa, Fs, D, Da))
        if A_arr.shape[1] != A_arr.shape[2]:
            raise DimensionError(f"A: each A_i must be square, got {A_arr.shape[1:]}")
        n = A_arr.shape[1]
        E_arr = np.asarray(E, dtype=float)
        if E_arr.shape != (n, n):
            raise DimensionError(f"E: expected shape {(n, n)}, got {E_arr.shape}")
        B_arr = _stack("B", B, q)
        C_arr = _stack("C", C, q)
        m = B_arr.shape[2]
        p = C_arr.shape[1]
        Fa_arr = np.zeros((q, n, 0)) if Fa is None else _stack("Fa", Fa, q)
        Fs_arr = np.zeros((q, p, 0)) if Fs is None else _stack("Fs", Fs, q)
        D_arr = np.zeros((q, p, m)) if D is None else _stack("D", D, q)
        Da_arr = np.zeros((q, p, Fa_arr.shape[2])) if Da is None else _stack("Da", Da, q)
        expected = {
            "B": (q, n, m),
            "C": (q, p, n),
            "D": (q, p, m),
            "Fa": (q, n, Fa_arr.shape[2]),
            "Da": (q, p, Fa_arr.shape[2]),
            "Fs": (q, p, Fs_arr.shape[2]),
        }
        got = {"B": B_arr, "C": C_arr, "D": D_arr, "Fa": Fa_arr, "Da": Da_arr, "Fs": Fs_arr}
        for name, shape in expected.items():
            if got[name].shape != shape:
                raise DimensionError(
                    f"{name}: expected shape {shape} (q, rows, cols), got {got[name].shape}"
                )
        n_f = Fa_arr.shape[2] + Fs_arr.shape[2]

        def names(label, given, count, default):
            if given is None:
                return tuple(f"{default}{i + 1}" for i in range(count))
            given = tuple(str(s) for s in given)
            if len(given) != count:
                raise DimensionError(f"{label}: expected {count} names, got {len(given)}")
            return given

        model = cls(
            E=E_arr,
            A=A_arr,
            B=B_arr,
            C=C_arr,
            D=D_arr,
            Fa=Fa_arr,
            Da=Da_arr,
            Fs=Fs_arr,
            state_names=names("state_names", state_names, n, "z"),
            input_names=names("input_names", input_names, m, "u"),
            output_names=names("output_names", output_names, p, "y"),
            fault_names=names("fault_names", fault_names, n_f, "f"),
            sample_time=None if sample_time is None else float(sample_time),
        )
        model._check_structure(max_a22_condition)
        for arr in (model.E, model.A, model.B, model.C, model.D, model.Fa, model.Da, model.Fs):
            arr.setflags(write=False)
        return model

    def _check_structure(self, max_a22_condition: float) -> None:
        n = self.n
        r = int(round(np.trace(self.E)))
        expected = np.zeros((n, n))
        expected[:r, :r] = np.eye(r)
        if not np.array_equal(self.E, expected):
            raise AssumptionError(
                "E: must be diag(I_r, 0) (eq. 2): identity on the differential variables "
                "first, zero on the algebraic ones"
            )
        if not 0 < r < n:
            raise AssumptionError(f"E: rank r = {r} must satisfy 0 < r < n = {n} (eq. 2)")
        for i, a22 in enumerate(self.A[:, r:, r:]):
            cond = np.linalg.cond(a22)
            if not np.isfinite(cond) or cond > max_a22_condition:
                raise AssumptionError(
                    f"rule {i + 1}: A22 is singular or ill conditioned (condition number "
                    f"{cond:.3g} > {max_a22_condition:.1g}); the algebraic variables "
                    "cannot be eliminated (eq. 8)"
                )

    # ------------------------------------------------------------- dimensions
    @property
    def q(self) -> int:
        """Number of rules."""
        return self.A.shape[0]

    @property
    def n(self) -> int:
        """Descriptor state dimension."""
        return self.A.shape[1]

    @property
    def r(self) -> int:
        """Number of differential variables, ``rank E``."""
        return int(round(np.trace(self.E)))

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.B.shape[2]

    @property
    def p(self) -> int:
        """Number of outputs."""
        return self.C.shape[1]

    @property
    def n_a(self) -> int:
        """Number of actuator faults."""
        return self.Fa.shape[2]

    @property
    def n_s(self) -> int:
        """Number of sensor faults."""
        return self.Fs.shape[2]

    @property
    def n_f(self) -> int:
        """Total number of faults, ``n_a + n_s``."""
        return self.n_a + self.n_s

    # ------------------------------------------------------------- simulation
    def step(self, weights, z, u, fa=None, fs=None) -> tuple[np.ndarray, np.ndarray]:
        """Solve eq. (1) for one step with given rule weights.

        The differential rows give ``Z1[k+1]`` directly; the algebraic rows are solved for
        ``Z2[k]`` from ``Z1[k]`` (they hold at every instant), so the returned descriptor
        state is consistent.  ``z`` only contributes its differential part.

        Returns
        -------
        z_consistent : ndarray, shape (n,)
            ``[Z1_k; Z2_k]`` with ``Z2_k`` solved from the algebraic rows.
        z1_next : ndarray, shape (r,)
            ``Z1_{k+1}``.
        """
        r = self.r
        mu = np.asarray(weights, dtype=float)
        fa = np.zeros(self.n_a) if fa is None else np.asarray(fa, dtype=float)
        A = np.einsum("i,ijk->jk", mu, self.A)
        B = np.einsum("i,ijk->jk", mu, self.B)
        Fa = np.einsum("i,ijk->jk", mu, self.Fa)
        z1 = np.asarray(z, dtype=float)[:r]
        rhs = -(A[r:, :r] @ z1 + B[r:] @ u + Fa[r:] @ fa)
        z2 = np.linalg.solve(A[r:, r:], rhs)
        zc = np.concatenate([z1, z2])
        z1_next = A[:r] @ zc + B[:r] @ u + Fa[:r] @ fa
        return zc, z1_next

    def output(self, weights, z, u, fa=None, fs=None) -> np.ndarray:
        """Output equation of eq. (1) for given rule weights."""
        mu = np.asarray(weights, dtype=float)
        fa = np.zeros(self.n_a) if fa is None else np.asarray(fa, dtype=float)
        fs = np.zeros(self.n_s) if fs is None else np.asarray(fs, dtype=float)
        C = np.einsum("i,ijk->jk", mu, self.C)
        D = np.einsum("i,ijk->jk", mu, self.D)
        Da = np.einsum("i,ijk->jk", mu, self.Da)
        Fs = np.einsum("i,ijk->jk", mu, self.Fs)
        return C @ z + D @ u + Da @ fa + Fs @ fs

    def to_dict(self) -> dict:
        """Arrays and labels as plain lists (JSON-serialisable)."""
        return {
            "E": self.E.tolist(),
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "D": self.D.tolist(),
            "Fa": self.Fa.tolist(),
            "Da": self.Da.tolist(),
            "Fs": self.Fs.tolist(),
            "state_names": list(self.state_names),
            "input_names": list(self.input_names),
            "output_names": list(self.output_names),
            "fault_names": list(self.fault_names),
            "sample_time": self.sample_time,
        }
