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

from observer.exceptions import AssumptionError, DimensionError, ModelError, SignalError
from observer.model_fields import LABEL_DEFAULTS, MATRIX_FIELDS, checked_fields
from observer.validation import positive_number, real_array

__all__ = ["DescriptorTSModel"]

#: Largest 2-norm condition number accepted for an ``A22_i`` block.  Past it the
#: elimination of the algebraic variables (eq. 8) loses more than ~6 of 16 digits.
MAX_A22_CONDITION = 1e10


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

    def __post_init__(self) -> None:
        """Types and shapes of a model built directly (:func:`_checked_fields`;
        ``from_matrices`` checks once and also the structure of eq. 2); typed errors, so
        no NaN or odd object reaches the maths."""
        fields = checked_fields({k: getattr(self, k) for k in MATRIX_FIELDS},
                                 {k: getattr(self, k) for k in LABEL_DEFAULTS},
                                 self.sample_time, shared=False)
        for name, value in fields.items():
            object.__setattr__(self, name, value)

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

        sample_time : float, optional
            Positive and finite, in seconds.

        Raises
        ------
        ModelError
            A matrix is no array of finite real numbers (a string, a mapping, a ragged
            nest, complex, NaN or inf entries), a label is not a string, or
            ``sample_time`` / ``max_a22_condition`` is not a positive finite number.
        DimensionError
            Shapes do not agree, the rule counts differ, or there is no rule or no output.
        AssumptionError
            ``E`` is not ``diag(I_r, 0)``, or an ``A22_i`` is singular or ill conditioned.
        """
        fields = checked_fields(
            {"E": E, "A": A, "B": B, "C": C, "Fa": Fa, "Fs": Fs, "D": D, "Da": Da},
            {"state_names": state_names, "input_names": input_names,
             "output_names": output_names, "fault_names": fault_names},
            sample_time, shared=True)
        fields["E"] = fields["E"].copy()  # frozen below: not the caller's
        model = cls.__new__(cls)  # checked above: not again by __post_init__
        for name, value in fields.items():
            object.__setattr__(model, name, value)
        model._check_structure(positive_number("max_a22_condition", max_a22_condition,
                                               value_error=ModelError, type_error=ModelError))
        for arr in (model.E, model.A, model.B, model.C, model.D, model.Fa, model.Da, model.Fs):
            arr.setflags(write=False)
        return model

    def _check_structure(self, max_a22_condition: float) -> None:
        n = self.n
        diagonal = np.diag(self.E)
        if not np.isin(diagonal, (0.0, 1.0)).all():  # before r is computed from the trace
            raise AssumptionError(
                "E: must be diag(I_r, 0) (eq. 2), got diagonal entries other than 0 and 1")
        r = int(np.count_nonzero(diagonal))
        expected = np.zeros((n, n))
        expected[:r, :r] = np.eye(r)
        if not np.array_equal(self.E, expected):
            raise AssumptionError(
                "E: must be diag(I_r, 0) (eq. 2): identity on the differential variables "
                "first, zero on the algebraic ones"
            )
        if not 0 < r < n:
            raise AssumptionError(f"E: rank r = {r} must satisfy 0 < r < n = {n} (eq. 2)")
        with np.errstate(all="ignore"):  # an overflowing condition number is inf: refused
            conds = [np.linalg.cond(a22) for a22 in self.A[:, r:, r:]]
        for i, cond in enumerate(conds):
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
    def _signal(self, name: str, value, size: int, *, allow_none: bool = True,
                sizes: tuple[int, ...] = ()) -> np.ndarray:
        """A finite real vector of length ``size`` (or one of ``sizes``); None: zeros."""
        if value is None and allow_none:
            return np.zeros(size)
        vec = np.atleast_1d(real_array(name, value, value_error=SignalError))
        if vec.ndim != 1 or vec.shape[0] not in (size, *sizes):
            raise DimensionError(f"{name}: expected shape ({size},), got {vec.shape}")
        return vec

    def step(self, weights, z, u, fa=None, fs=None) -> tuple[np.ndarray, np.ndarray]:
        """Solve eq. (1) for one step with given rule weights.

        The differential rows give ``Z1[k+1]`` directly; the algebraic rows are solved for
        ``Z2[k]`` from ``Z1[k]`` (they hold at every instant), so the returned descriptor
        state is consistent.  ``z`` (length ``n`` or ``r``) only contributes its
        differential part.

        Returns
        -------
        z_consistent : ndarray, shape (n,)
            ``[Z1_k; Z2_k]`` with ``Z2_k`` solved from the algebraic rows.
        z1_next : ndarray, shape (r,)
            ``Z1_{k+1}``.

        Raises
        ------
        DimensionError, SignalError
            An argument of the wrong length, or with NaN or inf entries.
        AssumptionError
            The blended ``A22`` is singular at these weights.
        """
        r = self.r
        mu = self._signal("weights", weights, self.q, allow_none=False)
        z1 = self._signal("z", z, self.n, allow_none=False, sizes=(r,))[:r]
        u = self._signal("u", u, self.m, allow_none=False)
        fa = self._signal("fa", fa, self.n_a)
        A = np.einsum("i,ijk->jk", mu, self.A)
        B = np.einsum("i,ijk->jk", mu, self.B)
        Fa = np.einsum("i,ijk->jk", mu, self.Fa)
        rhs = -(A[r:, :r] @ z1 + B[r:] @ u + Fa[r:] @ fa)
        try:
            z2 = np.linalg.solve(A[r:, r:], rhs)
        except np.linalg.LinAlgError:
            raise AssumptionError(f"weights: the blended A22 is singular at {mu}; the "
                                  "algebraic rows (eq. 1) have no unique solution") from None
        zc = np.concatenate([z1, z2])
        z1_next = A[:r] @ zc + B[:r] @ u + Fa[:r] @ fa
        return zc, z1_next

    def output(self, weights, z, u, fa=None, fs=None) -> np.ndarray:
        """Output equation of eq. (1) for given rule weights.

        Raises
        ------
        DimensionError, SignalError
            An argument of the wrong length, or with NaN or inf entries.
        """
        mu = self._signal("weights", weights, self.q, allow_none=False)
        z = self._signal("z", z, self.n, allow_none=False)
        u = self._signal("u", u, self.m, allow_none=False)
        fa = self._signal("fa", fa, self.n_a)
        fs = self._signal("fs", fs, self.n_s)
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
