"""Two classical estimators, the baselines the fuzzy observer (17) is compared with.

* :class:`ExtendedKalmanFilter`: the extended Kalman filter of a nonlinear discrete-time
  model ``x[k+1] = f(x_k, u_k) + w_k``, ``y_k = h(x_k, u_k) + v_k`` with user-given ``f``,
  ``h`` and their Jacobians.
* :class:`SteadyStateKalmanFilter`: the time-invariant Kalman filter of a linear model
  ``x[k+1] = A x_k + B u_k + w_k``, ``y_k = C x_k + D u_k + v_k``, its gain from the
  discrete algebraic Riccati equation (DARE); in :mod:`observer.steady_kalman`.

Both are written in the *one-step predictor* form the fuzzy observer has: the estimate
reported for sample ``k`` is ``x_{k|k-1}``, which has used the outputs ``y_0 .. y_{k-1}``
only (the observer's ``X1h_k`` of eq. (17) has seen the same).  A NaN in ``y_k`` means
that channel was not sampled: only the sampled channels enter the update, and a fully
missing sample is a pure prediction (as in :class:`observer.FuzzyObserver`).

Plain numpy (scipy for the DARE, imported when it is solved); the models are the caller's.
"""

from __future__ import annotations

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
    FilterTrajectory,
    LinearizedFunction,
    _as_2d,
    _check_square,
    _covariance,
    _linearised,
    _matrix,
    _raise_if_diverged,
    _vector,
)
from observer.steady_kalman import SteadyStateKalmanFilter
from observer.validation import real_array

__all__ = [
    "ExtendedKalmanFilter",
    "FilterTrajectory",
    "LinearizedFunction",
    "SteadyStateKalmanFilter",
]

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
        self._record_loop = None
        if H is None:
            self.output = output
        else:
            if H.shape != (p, n):
                raise DimensionError(f"output: expected an output matrix of shape ({p}, {n}),"
                                     f" got {H.shape}")
            self.output = self._linear_output
            self._fused = FusedLinearStep(transition, H, self.Q, self.R)

    def use_record_loop(self, loop) -> None:
        """Run :meth:`run`'s loop with ``loop`` instead of numpy (a linear output only).

        ``loop(u, y, x_initial, P_initial) -> (X, Y, Pd, x_next)`` (the predictions, their
        outputs, the diagonals of ``P_{k|k-1}`` and ``x_{N|N-1}``) must compute this filter
        with its linear output (:mod:`observer.ekf_fused`), e.g. a compiled loop of a known
        transition (:mod:`testbed.estimators.compiled`); the inputs reach it checked as
        :meth:`run` checks them, its outputs are checked for overflow as the numpy loop's
        are, and it raises :class:`~observer.exceptions.DivergenceError` where the numpy
        loop would (a singular innovation covariance).  None: the numpy loop again;
        :meth:`step` always uses numpy.

        Raises
        ------
        ArgumentTypeError
            The filter's output is not a constant matrix.
        """
        if loop is not None and self._fused is None:
            raise ArgumentTypeError("loop: a record loop needs a linear output (the filter "
                                    "was built with an output function)")
        self._record_loop = loop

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
            if self._record_loop is not None:
                X, Y, Pd, x = self._record_loop(u, y, x, P)
            elif self._fused is not None:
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
