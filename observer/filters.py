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
import scipy.linalg

from observer.exceptions import DimensionError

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


def _check_square(name: str, mat: np.ndarray, size: int) -> None:
    if mat.shape != (size, size):
        raise DimensionError(f"{name}: expected shape ({size}, {size}), got {mat.shape}")


def _as_2d(u, y, m: int, p: int) -> tuple[np.ndarray, np.ndarray]:
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.ndim == 1:
        u = u[:, None]
    if y.ndim == 1:
        y = y[:, None]
    n_samples = y.shape[0]
    if u.shape != (n_samples, m) or y.shape != (n_samples, p):
        raise DimensionError(
            f"u, y: expected shapes ({n_samples}, {m}) and ({n_samples}, {p}), "
            f"got {u.shape} and {y.shape}"
        )
    return u, y


class ExtendedKalmanFilter:
    """Extended Kalman filter for ``x+ = f(x, u) + w``, ``y = h(x, u) + v``.

    Parameters
    ----------
    transition : LinearizedFunction
        ``(x, u) -> (f(x, u), df/dx)``, shapes ``(n,)`` and ``(n, n)``.
    output : LinearizedFunction
        ``(x, u) -> (h(x, u), dh/dx)``, shapes ``(p,)`` and ``(p, n)``.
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

    References
    ----------
    Simon, *Optimal State Estimation*, Wiley 2006, section 13.2 (the discrete-time EKF).
    """

    def __init__(self, transition: LinearizedFunction, output: LinearizedFunction,
                 process_cov, measurement_cov, n_inputs: int = 1):
        self.transition = transition
        self.output = output
        self.Q = np.asarray(process_cov, dtype=float)
        self.R = np.asarray(measurement_cov, dtype=float)
        n, p = self.Q.shape[0], self.R.shape[0]
        _check_square("process_cov", self.Q, n)
        _check_square("measurement_cov", self.R, p)
        self.n, self.p, self.m = n, p, int(n_inputs)
        self._eye = np.eye(n)

    def update(self, x, P, u, y) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Measurement update with ``y_k`` (NaN channels skipped).

        Returns
        -------
        x_post, P_post, y_pred
            ``y_pred = h(x, u)`` is the prediction of ``y_k`` before the update.
        """
        y_pred, H = self.output(x, u)
        sampled = np.isfinite(y)
        if not sampled.any():
            return x, P, y_pred
        if sampled.all():
            Hs, Rs, innovation = H, self.R, y - y_pred
        else:
            Hs, Rs = H[sampled], self.R[np.ix_(sampled, sampled)]
            innovation = y[sampled] - y_pred[sampled]
        S = Hs @ P @ Hs.T + Rs
        K = np.linalg.solve(S, Hs @ P).T  # S and P symmetric: (S^-1 H P)' = P H' S^-1
        x_post = x + K @ innovation
        IKH = self._eye - K @ Hs
        P_post = IKH @ P @ IKH.T + K @ Rs @ K.T
        return x_post, P_post, y_pred

    def predict(self, x, P, u) -> tuple[np.ndarray, np.ndarray]:
        """Time update: ``x- = f(x, u)``, ``P- = F P F' + Q``."""
        x_next, F = self.transition(x, u)
        P_next = F @ P @ F.T + self.Q
        return x_next, 0.5 * (P_next + P_next.T)

    def run(self, u, y, x_initial, P_initial) -> FilterTrajectory:
        """Filter a whole record and return the one-step predictions.

        Parameters
        ----------
        u : (N, m) inputs ``u_k``, held over ``[t_k, t_k + T)``.
        y : (N, p) outputs ``y_k`` (NaN: not sampled).
        x_initial : (n,) ``x_{0|-1}``.
        P_initial : (n, n) ``P_{0|-1}``.
        """
        u, y = _as_2d(u, y, self.m, self.p)
        x = np.asarray(x_initial, dtype=float).copy()
        P = np.asarray(P_initial, dtype=float).copy()
        if x.shape != (self.n,):
            raise DimensionError(f"x_initial: expected shape ({self.n},), got {x.shape}")
        _check_square("P_initial", P, self.n)
        N = y.shape[0]
        X = np.empty((N, self.n))
        Y = np.empty((N, self.p))
        Pd = np.empty((N, self.n))
        for k in range(N):
            X[k], Pd[k] = x, np.diag(P)
            x_post, P_post, Y[k] = self.update(x, P, u[k], y[k])
            x, P = self.predict(x_post, P_post, u[k])
        return FilterTrajectory(x_pred=X, y_pred=Y, x_next=x, p_pred_diag=Pd)


class SteadyStateKalmanFilter:
    """Time-invariant Kalman filter of a linear model, gain from the DARE.

    Parameters
    ----------
    A, B, C, D : array_like
        ``(n, n)``, ``(n, m)``, ``(p, n)``, ``(p, m)``.
    process_cov, measurement_cov : array_like
        ``Q`` (n, n) positive semidefinite, ``R`` (p, p) positive definite.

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

    def __init__(self, A, B, C, D, process_cov, measurement_cov):
        self.A = np.asarray(A, dtype=float)
        self.B = np.asarray(B, dtype=float)
        self.C = np.asarray(C, dtype=float)
        self.D = np.asarray(D, dtype=float)
        self.Q = np.asarray(process_cov, dtype=float)
        self.R = np.asarray(measurement_cov, dtype=float)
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
        self.P = scipy.linalg.solve_discrete_are(self.A.T, self.C.T, self.Q, self.R)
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
        """Filter a whole record and return the one-step predictions ``x_{k|k-1}``."""
        u, y = _as_2d(u, y, self.m, self.p)
        x = np.asarray(x_initial, dtype=float).copy()
        if x.shape != (self.n,):
            raise DimensionError(f"x_initial: expected shape ({self.n},), got {x.shape}")
        N = y.shape[0]
        X = np.empty((N, self.n))
        Y = np.empty((N, self.p))
        A, B, C, D = self.A, self.B, self.C, self.D
        for k in range(N):
            X[k] = x
            Y[k] = C @ x + D @ u[k]
            sampled = np.isfinite(y[k])
            if sampled.all():
                x = x + self.gain @ (y[k] - Y[k])
            elif sampled.any():
                key = tuple(sampled)
                if key not in self._gains:
                    self._gains[key] = self._subset_gain(sampled)
                x = x + self._gains[key] @ (y[k, sampled] - Y[k, sampled])
            x = A @ x + B @ u[k]
        Pd = np.broadcast_to(np.diag(self.P), (N, self.n)).copy()
        return FilterTrajectory(x_pred=X, y_pred=Y, x_next=x, p_pred_diag=Pd)
