"""The steady-state Kalman filter of a linear model, its gain from the DARE.

The time-invariant filter of ``x[k+1] = A x_k + B u_k + w_k``, ``y_k = C x_k + D u_k +
v_k`` in the one-step predictor form of :mod:`observer.filters` (the estimate of sample
``k`` has used ``y_0 .. y_{k-1}``; a NaN channel is not sampled).  Importable from
:mod:`observer.filters` with the extended Kalman filter.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from observer.exceptions import DimensionError, ParameterError
from observer.filter_checks import (
    FilterTrajectory,
    _as_2d,
    _check_square,
    _covariance,
    _matrix,
    _raise_if_diverged,
    _vector,
)

__all__ = ["SteadyStateKalmanFilter"]


class SteadyStateKalmanFilter:
    """Time-invariant Kalman filter of a linear model, gain from the DARE.

    Parameters
    ----------
    A, B, C, D : array_like
        ``(n, n)``, ``(n, m)``, ``(p, n)``, ``(p, m)``.
    process_cov, measurement_cov : array_like
        ``Q`` (n, n) positive semidefinite, ``R`` (p, p) positive definite.
    dare_solver : callable, optional
        ``(a, b, q, r) -> X`` with the signature and the answer of
        ``scipy.linalg.solve_discrete_are`` (the default, imported when called), e.g.
        :func:`observer.numeric_cache.cached_solve_discrete_are`, which reads the answer
        of the same inputs from the on-disk cache.

    Attributes
    ----------
    P : (n, n)
        The stabilising solution of the filter DARE (the steady prior covariance)
        ``P = A P A' - A P C' (C P C' + R)^-1 C P A' + Q``
        (``scipy.linalg.solve_discrete_are(A', C', Q, R)``).
    gain : (n, p)
        The update gain ``K = P C' (C P C' + R)^-1``; the predictor's gain is ``A K``.

    Notes
    -----
    Predictor form: ``x_{k+1|k} = A (x_{k|k-1} + K (y_k - C x_{k|k-1} - D u_k)) + B u_k``.
    For a sample with some channels missing, the gain of the sampled subset ``s`` is
    ``P C_s' (C_s P C_s' + R_ss)^-1`` with the same steady ``P`` (an approximation: the
    covariance is not propagated); a fully missing sample is a pure prediction.

    References
    ----------
    Anderson and Moore, *Optimal Filtering*, Prentice-Hall 1979, section 4.4.
    """

    def __init__(self, A, B, C, D, process_cov, measurement_cov, *,
                 dare_solver: Callable | None = None):
        self.A = _matrix("A", A)
        self.B = _matrix("B", B)
        self.C = _matrix("C", C)
        self.D = _matrix("D", D)
        self.Q = _covariance("process_cov", process_cov, definite=False)
        self.R = _covariance("measurement_cov", measurement_cov, definite=True)
        n, m, p = self.A.shape[0], self.B.shape[1], self.C.shape[0]
        _check_square("A", self.A, n)
        _check_square("process_cov", self.Q, n)
        _check_square("measurement_cov", self.R, p)
        if self.B.shape != (n, m) or self.C.shape != (p, n) or self.D.shape != (p, m):
            raise DimensionError(
                f"B, C, D: expected shapes ({n}, {m}), ({p}, {n}), ({p}, {m}), got "
                f"{self.B.shape}, {self.C.shape}, {self.D.shape}"
            )
        self.n, self.m, self.p = n, m, p
        self.P = _dare(self.A, self.C, self.Q, self.R, dare_solver)
        self.gain = self._subset_gain(np.ones(p, dtype=bool))
        self._gains = {(True,) * p: self.gain}
        self._record_loop = None

    def use_record_loop(self, loop) -> None:
        """Run :meth:`run`'s loop with ``loop`` instead of numpy.

        ``loop(u, y, x_initial, X, Y) -> x_next`` writes the predictions ``x_{k|k-1}`` and
        their outputs into ``X`` and ``Y`` (the recursion of the class Notes, the subset
        gains of :meth:`subset_gain` on samples with missing channels), e.g. a compiled
        loop (:mod:`testbed.estimators.compiled`); the inputs reach it checked as
        :meth:`run` checks them, its outputs are checked for overflow as the numpy loop's
        are.  None: the numpy loop again; :meth:`step` always uses numpy.
        """
        self._record_loop = loop

    def subset_gain(self, sampled: np.ndarray) -> np.ndarray:
        """The update gain (n, s) of the channels ``sampled`` (p,) bool (class Notes),
        computed once per subset and kept."""
        sampled = np.asarray(sampled, dtype=bool)
        key = tuple(sampled.tolist())
        if key not in self._gains:
            self._gains[key] = self._subset_gain(sampled)
        return self._gains[key]

    def _subset_gain(self, sampled: np.ndarray) -> np.ndarray:
        Cs = self.C[sampled]
        S = Cs @ self.P @ Cs.T + self.R[np.ix_(sampled, sampled)]
        return np.linalg.solve(S, Cs @ self.P).T

    def riccati_residual(self) -> float:
        """Largest entry of ``|A P A' - A P C'(C P C' + R)^-1 C P A' + Q - P|``."""
        A, C, P = self.A, self.C, self.P
        S = C @ P @ C.T + self.R
        rhs = A @ P @ A.T - A @ P @ C.T @ np.linalg.solve(S, C @ P @ A.T) + self.Q
        return float(np.max(np.abs(rhs - P)))

    def run(self, u, y, x_initial) -> FilterTrajectory:
        """Filter a whole record and return the one-step predictions ``x_{k|k-1}``.

        Raises
        ------
        DimensionError, SignalError
            Bad shapes, NaN or inf in ``u`` or ``x_initial``, inf in ``y``.
        DivergenceError
            The estimate overflows (the first such sample is named).
        """
        u, y = _as_2d(u, y, self.m, self.p)
        x = _vector("x_initial", x_initial, self.n).copy()
        N = y.shape[0]
        X = np.empty((N, self.n))
        Y = np.empty((N, self.p))
        with np.errstate(all="ignore"):  # an overflow is refused below, not warned about
            loop = self._loop if self._record_loop is None else self._record_loop
            x = loop(u, y, x, X, Y)
        _raise_if_diverged("run", X, Y, x[None])
        Pd = np.broadcast_to(np.diag(self.P), (N, self.n)).copy()
        return FilterTrajectory(x_pred=X, y_pred=Y, x_next=x, p_pred_diag=Pd)

    def step(self, x, u_k, y_k) -> tuple[np.ndarray, np.ndarray]:
        """One predictor step: ``(x_{k+1|k}, y_pred_k)`` from ``x_{k|k-1}``, ``u_k``, ``y_k``.

        ``y_k`` may hold NaN (channels not sampled); the same arithmetic as :meth:`run`.

        Raises
        ------
        DimensionError, SignalError
            Bad shapes, NaN or inf in ``x`` or ``u_k``, inf in ``y_k``.
        """
        x = _vector("x", x, self.n)
        u_k = _vector("u", u_k, self.m)
        y_k = _vector("y", y_k, self.p, allow_nan=True)
        with np.errstate(all="ignore"):
            x_next, y_pred = self._step(x, u_k, y_k)
        _raise_if_diverged("step", x_next[None], y_pred[None])
        return x_next, y_pred

    def _step(self, x, u_k, y_k) -> tuple[np.ndarray, np.ndarray]:
        """The predictor recursion of the class docstring, one sample."""
        y_pred = self.C @ x + self.D @ u_k
        sampled = np.isfinite(y_k)
        if sampled.all():
            x = x + self.gain @ (y_k - y_pred)
        elif sampled.any():
            x = x + self.subset_gain(sampled) @ (y_k[sampled] - y_pred[sampled])
        return self.A @ x + self.B @ u_k, y_pred

    def _loop(self, u, y, x, X, Y) -> np.ndarray:
        """:meth:`_step` over the record, into ``X`` and ``Y``; a sample with every channel
        (known for the whole record at once) is :meth:`_step`'s first branch written out:
        the same operations in the same order, bit for bit (a test)."""
        A, B, C, D, gain = self.A, self.B, self.C, self.D, self.gain
        full = np.isfinite(y).all(axis=1).tolist()
        for k in range(y.shape[0]):
            X[k] = x
            if full[k]:
                u_k = u[k]
                y_pred = C @ x + D @ u_k
                x = x + gain @ (y[k] - y_pred)
                x, Y[k] = A @ x + B @ u_k, y_pred
            else:
                x, Y[k] = self._step(x, u[k], y[k])
        return x


def _scipy_dare(a, b, q, r) -> np.ndarray:
    """``scipy.linalg.solve_discrete_are`` (scipy imported on first use)."""
    import scipy.linalg

    return scipy.linalg.solve_discrete_are(a, b, q, r)


def _dare(A, C, Q, R, solver: Callable | None = None) -> np.ndarray:
    """The stabilising solution of the filter DARE by ``solver`` (default: scipy's);
    ``ParameterError`` when none exists."""
    solver = _scipy_dare if solver is None else solver
    try:
        with np.errstate(all="ignore"):
            P = solver(A.T, C.T, Q, R)
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise ParameterError(f"A, C, process_cov: the filter DARE has no stabilising "
                             f"solution (is (A, C) detectable?): {exc}") from None
    if not np.isfinite(P).all():
        raise ParameterError("A, C, process_cov: the filter DARE solution is not finite")
    return P
