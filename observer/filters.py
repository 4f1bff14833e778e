"""Two classical estimators, the baselines the fuzzy observer (17) is compared with.

* :class:`ExtendedKalmanFilter`: the extended Kalman filter of a nonlinear discrete-time
  model ``x[k+1] = f(x_k, u_k) + w_k``, ``y_k = h(x_k, u_k) + v_k`` with user-given ``f``,
  ``h`` and their Jacobians.
* :class:`SteadyStateKalmanFilter`: the time-invariant Kalman filter of a linear model
  ``x[k+1] = A x_k + B u_k + w_k``, ``y_k = C x_k + D u_k + v_k``, its gain from the
  discrete algebraic Riccati equation (DARE).

Both are written in the *one-step predictor* form the fuzzy observer has: the estimate
reported for sample ``k`` is ``x_{k|k-1}``, which has used the outputs ``y_0 .. y_{k-1}``
only (the observer's ``X1h_k`` of eq. (17) has seen the same).  A NaN in ``y_k`` means
that channel was not sampled: only the sampled channels enter the update, and a fully
missing sample is a pure prediction (as in :class:`observer.FuzzyObserver`).

Plain numpy and scipy; the models are the caller's.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from observer.ekf_fused import FusedLinearStep
from observer.exceptions import (
    ArgumentTypeError,
    DimensionError,
    DivergenceError,
    ParameterError,
    SignalError,
)
from observer.filter_checks import (
    _as_2d,
    _check_square,
    _covariance,
    _linearised,
    _matrix,
    _raise_if_diverged,
    _vector,
)
from observer.validation import real_array

__all__ = [
    "ExtendedKalmanFilter",
    "FilterTrajectory",
    "LinearizedFunction",
    "SteadyStateKalmanFilter",
]

#: ``fn(x, u) -> (value, jacobian)``: a model function and its Jacobian with respect to
#: ``x``, both evaluated at ``(x, u)``.
LinearizedFunction = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass
class FilterTrajectory:
    """A filter's signals over a record, one row per sample ``k``.

    Attributes
    ----------
    x_pred : (N, n) ``x_{k|k-1}``, the prediction of sample ``k`` from ``y_0 .. y_{k-1}``.
    y_pred : (N, p) ``h(x_{k|k-1}, u_k)``, the predicted output of sample ``k``.
    x_next : (n,) ``x_{N|N-1}``, the prediction after the last sample.
    p_pred_diag : (N, n) diagonal of the prior covariance ``P_{k|k-1}``.
    """

    x_pred: np.ndarray
    y_pred: np.ndarray
    x_next: np.ndarray
    p_pred_diag: np.ndarray


class ExtendedKalmanFilter:
    """Extended Kalman filter for ``x+ = f(x, u) + w``, ``y = h(x, u) + v``.

    Parameters
    ----------
    transition : LinearizedFunction
        ``(x, u) -> (f(x, u), df/dx)``, shapes ``(n,)`` and ``(n, n)``.
    output : LinearizedFunction or (p, n) array_like
        ``(x, u) -> (h(x, u), dh/dx)``, shapes ``(p,)`` and ``(p, n)``; or a constant
        matrix ``H`` for a linear output ``h(x, u) = H x``, which :meth:`run` and
        :meth:`step` then compute in one pass per sample (:mod:`observer.ekf_fused`).
    process_cov : (n, n) array_like
        ``Q = E[w w']``.
    measurement_cov : (p, p) array_like
        ``R = E[v v']``, positive definite.
    n_inputs : int
        ``m``, the length of ``u``.

    Notes
    -----
    Update (a NaN-free subset ``s`` of the channels): ``S = H_s P H_s' + R_ss``,
    ``K = P H_s' S^-1``, ``x+ = x + K (y_s - h_s)``, ``P+ = (I - K H_s) P (I - K H_s)' +
    K R_ss K'`` (Joseph form, symmetric and positive semidefinite in floating point).
    Prediction: ``x- = f(x+, u)``, ``P- = F P+ F' + Q`` with ``F = df/dx`` at ``x+``.
    With a linear output the two are one product per sample (:mod:`observer.ekf_fused`):
    the same filter, equal to the separate steps to rounding.

    References
    ----------
    Simon, *Optimal State Estimation*, Wiley 2006, section 13.2 (the discrete-time EKF).
    """

    def __init__(self, transition: LinearizedFunction,
                 output: LinearizedFunction | np.ndarray, process_cov, measurement_cov,
                 n_inputs: int = 1):
        if not callable(transition):
            raise ArgumentTypeError(f"transition: expected a callable (x, u) -> (value, "
                                    f"jacobian), got {type(transition).__name__}")
        H = None
        if isinstance(output, np.ndarray | list | tuple):
            H = _matrix("output", output)  # a constant output matrix: y = H x
        elif not callable(output):
            raise ArgumentTypeError(f"output: expected a callable (x, u) -> (value, "
                                    f"jacobian) or an output matrix, got "
                                    f"{type(output).__name__}")
        if isinstance(n_inputs, bool) or not isinstance(n_inputs, int | np.integer):
            raise ArgumentTypeError(f"n_inputs: expected an integer, got {n_inputs!r}")
        if n_inputs < 0:
            raise ParameterError(f"n_inputs: must be >= 0, got {n_inputs}")
        self.transition = transition
        self.Q = _covariance("process_cov", process_cov, definite=False)
        self.R = _covariance("measurement_cov", measurement_cov, definite=True)
        n, p = self.Q.shape[0], self.R.shape[0]
        self.n, self.p, self.m = n, p, int(n_inputs)
        self._eye = np.eye(n)
        self._fused = None
        if H is None:
            self.output = output
        else:
            if H.shape != (p, n):
                raise DimensionError(f"output: expected an output matrix of shape ({p}, {n}),"
                                     f" got {H.shape}")
            self.output = self._linear_output
            self._fused = FusedLinearStep(transition, H, self.Q, self.R)

    def _linear_output(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """``h(x, u) = H x`` and its Jacobian ``H`` (a constant output matrix)."""
        H = self._fused.H
        return H.dot(x), H

    def _state(self, x, P) -> tuple[np.ndarray, np.ndarray]:
        x = _vector("x", x, self.n)
        P = real_array("P", P, value_error=SignalError, type_error=SignalError)
        _check_square("P", P, self.n)
        return x, P

    def update(self, x, P, u, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measurement update with ``y_k`` (NaN channels skipped).

        Returns
        -------
        x_post, P_post, y_pred
            ``y_pred = h(x, u)`` is the prediction of ``y_k`` before the update.

        Raises
        ------
        DimensionError, SignalError
            Arguments of the wrong shape, NaN or inf (inf only, for ``y``).
        DivergenceError
            The innovation covariance is singular or the update is not finite.
        """
        x, P = self._state(x, P)
        u = _vector("u", u, self.m)
        y = _vector("y", y, self.p, allow_nan=True)
        with np.errstate(all="ignore"):
            x_post, P_post, y_pred = self._update(x, P, u, y)
        _raise_if_diverged("update", x_post[None], P_post[None], y_pred[None])
        return x_post, P_post, y_pred

    def _update(self, x, P, u, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        y_pred, H = _linearised("output", self.output(x, u), self.p, self.n)
        sampled = np.isfinite(y)
        if not sampled.any():
            return x, P, y_pred
        if sampled.all():
            Hs, Rs, innovation = H, self.R, y - y_pred
        else:
            Hs, Rs = H[sampled], self.R[np.ix_(sampled, sampled)]
            innovation = y[sampled] - y_pred[sampled]
        S = Hs @ P @ Hs.T + Rs
        try:
            K = np.linalg.solve(S, Hs @ P).T  # S and P symmetric: (S^-1 H P)' = P H' S^-1
        except np.linalg.LinAlgError:
            raise DivergenceError("update: the innovation covariance H P H' + R is "
                                  "singular (a diverged covariance)") from None
        x_post = x + K @ innovation
        IKH = self._eye - K @ Hs
        P_post = IKH @ P @ IKH.T + K @ Rs @ K.T
        return x_post, P_post, y_pred

    def predict(self, x, P, u) -> tuple[np.ndarray, np.ndarray]:
        """Time update: ``x- = f(x, u)``, ``P- = F P F' + Q``.

        Raises
        ------
        DimensionError, SignalError
            Arguments of the wrong shape, NaN or inf.
        DivergenceError
            The prediction is not finite.
        """
        x, P = self._state(x, P)
        u = _vector("u", u, self.m)
        with np.errstate(all="ignore"):
            x_next, P_next = self._predict(x, P, u)
        _raise_if_diverged("predict", x_next[None], P_next[None])
        return x_next, P_next

    def _predict(self, x, P, u) -> tuple[np.ndarray, np.ndarray]:
        x_next, F = _linearised("transition", self.transition(x, u), self.n, self.n)
        P_next = F @ P @ F.T + self.Q
        return x_next, 0.5 * (P_next + P_next.T)

    def run(self, u, y, x_initial, P_initial) -> FilterTrajectory:
        """Filter a whole record and return the one-step predictions.

        Parameters
        ----------
        u : (N, m) inputs ``u_k``, held over ``[t_k, t_k + T)``; finite.
        y : (N, p) outputs ``y_k`` (NaN: not sampled; inf is refused).
        x_initial : (n,) ``x_{0|-1}``, finite.
        P_initial : (n, n) ``P_{0|-1}``, symmetric positive semidefinite.

        Raises
        ------
        DimensionError, SignalError, ParameterError
            Bad shapes or values of the arguments.
        DivergenceError
            The estimate overflows (the first such sample is named).
        """
        u, y = _as_2d(u, y, self.m, self.p)
        x = _vector("x_initial", x_initial, self.n).copy()
        P = _covariance("P_initial", P_initial, definite=False).copy()
        _check_square("P_initial", P, self.n)
        with np.errstate(all="ignore"):  # an overflow is refused below, not warned about
            if self._fused is not None:
                X, Y, Pd, x = self._fused.run(u, y, x, P)
            else:
                X, Y, Pd, x = self._loop(u, y, x, P)
        _raise_if_diverged("run", X, Y, Pd, x[None])
        return FilterTrajectory(x_pred=X, y_pred=Y, x_next=x, p_pred_diag=Pd)

    def _loop(self, u, y, x, P) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`update` then :meth:`predict`, sample by sample (a nonlinear output)."""
        N = y.shape[0]
        X = np.empty((N, self.n))
        Y = np.empty((N, self.p))
        Pd = np.empty((N, self.n))
        for k in range(N):
            X[k], Pd[k] = x, np.diag(P)
            x_post, P_post, Y[k] = self._update(x, P, u[k], y[k])
            x, P = self._predict(x_post, P_post, u[k])
        return X, Y, Pd, x

    def step(self, x, P, u, y) -> tuple[np.ndarray, np.ndarray]:
        """One sample: the update with ``y_k`` then the prediction, as :meth:`run` does it.

        ``(x_{k+1|k}, P_{k+1|k})`` from ``x_{k|k-1}`` (n,), ``P_{k|k-1}`` (n, n), ``u_k``
        (m,) and ``y_k`` (p,, NaN: not sampled); a loop of :meth:`step` gives :meth:`run`'s
        predictions bit for bit.  Raises as :meth:`update` does.
        """
        x, P = self._state(x, P)
        u = _vector("u", u, self.m)
        y = _vector("y", y, self.p, allow_nan=True)
        with np.errstate(all="ignore"):
            if self._fused is not None:
                x_next, P_next = self._fused.step(x, P, u, y)
            else:
                x_post, P_post, _ = self._update(x, P, u, y)
                x_next, P_next = self._predict(x_post, P_post, u)
        _raise_if_diverged("step", x_next[None], P_next[None])
        return x_next, P_next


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
        self._gains = {tuple(np.ones(p, dtype=bool)): self.gain}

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
            x = self._loop(u, y, x, X, Y)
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
            key = tuple(sampled)
            if key not in self._gains:
                self._gains[key] = self._subset_gain(sampled)
            x = x + self._gains[key] @ (y_k[sampled] - y_pred[sampled])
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
