"""The fuzzy observer of eq. (17), with weights computed from the estimate.

.. math::

    \\hat X^1_{k+1} = \\sum_i \\mu_i(\\hat\\omega_k)(\\tilde Q_i \\hat X^1_k + \\tilde R_i u_k
                      - W_i(\\hat y_k - y_k)),\\quad
    \\hat X^2_k = \\sum_i \\mu_i(\\hat\\omega_k)(\\tilde M_i \\hat X^1_k + N_i u_k),\\quad
    \\hat y_k = \\sum_i \\mu_i(\\hat\\omega_k)(\\tilde T_i \\hat X^1_k + U_i u_k)

with :math:`\\hat\\omega_k = (\\hat X^1_k, u_k)`.  Each step blends the stacked per-rule
matrices with one ``tensordot`` (no Python loop over rules).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from observer.decomposition import AugmentedModel
from observer.exceptions import (
    ArgumentTypeError,
    DimensionError,
    DivergenceError,
    ParameterError,
    SignalError,
)
from observer.validation import real_array

__all__ = ["FuzzyObserver", "ObserverTrajectory", "PremiseFunction", "RecordLoop"]

#: ``premise(x1, u) -> weights``: rule weights (q,) from an augmented state and input.
PremiseFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]

#: ``loop(u, y, x1_initial) -> (X1, X2, Y, weights, x1_next)``: eq. (17) over a record
#: (:meth:`FuzzyObserver.use_record_loop`).
RecordLoop = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, ...]]

_WEIGHT_TOL = 1e-9


def _convex(mu: np.ndarray) -> np.ndarray:
    """Per row of ``mu`` (..., q): finite, ``>= 0`` and summing to 1 (eq. 5), within
    ``_WEIGHT_TOL``."""
    with np.errstate(invalid="ignore"):
        return (np.isfinite(mu).all(axis=-1) & (np.abs(mu.sum(axis=-1) - 1.0) <= _WEIGHT_TOL)
                & (mu.min(axis=-1) >= -_WEIGHT_TOL))


def _weights_array(name: str, value) -> np.ndarray:
    """Weights as a float array (NaN and inf kept: refused as "not convex" by the caller)."""
    return real_array(name, value, allow_nan=True, value_error=SignalError,
                      type_error=SignalError) if not _is_float_array(value) else value


def _is_float_array(value) -> bool:
    return isinstance(value, np.ndarray) and value.dtype == np.float64


def _record(name: str, value, allow_nan: bool = False) -> np.ndarray:
    """A record as a float array: u and initial estimates finite, y without inf."""
    return real_array(name, value, allow_nan=allow_nan, value_error=SignalError,
                      type_error=SignalError)


@dataclass
class ObserverTrajectory:
    """Observer signals over a run, one row per sample ``k``.

    Attributes
    ----------
    x1 : (N, n1) ``X1h_k = [Z1h_k; fh_k]`` (the estimate used at sample k).
    x2 : (N, n - r) ``X2h_k``.
    y : (N, p) ``yh_k``.
    weights : (N, q) ``mu(wh_k)``, the weights the observer used.
    x1_next : (n1,) ``X1h_N``, the prediction after the last sample.
    """

    x1: np.ndarray
    x2: np.ndarray
    y: np.ndarray
    weights: np.ndarray
    x1_next: np.ndarray


class FuzzyObserver:
    """Observer (17) for an augmented model (16) with gains ``W`` (q, n1, p).

    Parameters
    ----------
    aug : AugmentedModel
    gains : array_like, shape (q, n1, p)
        ``W_i``, finite real numbers.
    premise : PremiseFunction
        Weights from ``(X1h_k, u_k)`` (unmeasured premise: the estimate is used).

    Raises
    ------
    ArgumentTypeError
        ``aug`` is no :class:`AugmentedModel`, ``premise`` is not callable, or the gains
        are no real numbers.
    DimensionError
        The gains are not of shape (q, n1, p).
    ParameterError
        A gain is NaN or infinite.

    Notes
    -----
    A NaN in ``y_k`` means that channel was not sampled: its innovation is set to zero,
    so a fully missing sample is a pure prediction, and NaN never enters the state.  An
    infinite ``y_k``, a NaN or inf in ``u_k`` or in the initial estimate is refused
    (:class:`~observer.exceptions.SignalError`); an estimate that overflows from finite
    data raises :class:`~observer.exceptions.DivergenceError` instead of returning NaN.
    """

    def __init__(self, aug: AugmentedModel, gains, premise: PremiseFunction):
        if not isinstance(aug, AugmentedModel):
            raise ArgumentTypeError(f"aug: expected an AugmentedModel (observer."
                                    f"augmented_model), got {type(aug).__name__}")
        if not callable(premise):
            raise ArgumentTypeError(f"premise: expected a callable (x1, u) -> weights, got "
                                    f"{type(premise).__name__}")
        W = real_array("gains", gains, value_error=ParameterError)
        if W.shape != (aug.q, aug.n1, aug.p):
            raise DimensionError(
                f"gains: expected shape {(aug.q, aug.n1, aug.p)} (q, n1, p), got {W.shape}"
            )
        self.aug = aug
        self.gains = W
        self.premise = premise
        n1, m = aug.n1, aug.m
        # Stacked per-rule blocks: next = [Qt Rt W] @ [x1; u; -e], out = [Tt U] @ [x1; u].
        self._dyn = np.concatenate([aug.Qt, aug.Rt, -W], axis=2)
        self._out = np.concatenate([aug.Tt, aug.U], axis=2)
        self._alg = np.concatenate([aug.Mt, aug.N], axis=2)
        self._n1, self._m = n1, m
        self._record_loop: RecordLoop | None = None

    def use_record_loop(self, loop: RecordLoop | None) -> None:
        """Run :meth:`run`'s loop (weights from the premise) with ``loop`` instead of numpy.

        ``loop(u, y, x1_initial) -> (X1, X2, Y, weights, x1_next)`` must compute eq. (17)
        with this observer's matrices and premise, e.g. a compiled loop of a known premise
        (:mod:`testbed.estimators.compiled`); the inputs reach it checked as :meth:`run`
        checks them, and its outputs are checked for overflow and convex weights as the
        numpy loop's are.  None: the numpy loop again.  Measured-premise runs (given
        ``weights``) and :meth:`step` always use numpy.
        """
        self._record_loop = loop

    def _weights(self, x1, u, weights):
        mu = self.premise(x1, u) if weights is None else weights
        mu = _weights_array("weights", mu)
        if mu.shape != (self.aug.q,):
            raise DimensionError(f"weights: expected shape ({self.aug.q},), got {mu.shape}")
        if not _convex(mu):
            raise SignalError(f"weights: must be convex (eq. 5), got {mu}")
        return mu

    def _vector(self, name: str, value, size: int, allow_nan: bool = False) -> np.ndarray:
        vec = np.atleast_1d(_record(name, value, allow_nan))
        if vec.shape != (size,):
            raise DimensionError(f"{name}: expected shape ({size},), got {vec.shape}")
        return vec

    def step(self, x1, u, y, weights=None):
        """One step of eq. (17).

        Parameters
        ----------
        x1 : (n1,) current estimate ``X1h_k``.
        u : (m,) input ``u_k``.
        y : (p,) measurement ``y_k`` (NaN entries: not sampled).
        weights : (q,), optional
            Measured-premise mode: use these weights instead of ``premise(x1, u)``.

        Returns
        -------
        x1_next, x2, y_hat, weights

        Raises
        ------
        DimensionError, SignalError
            See :meth:`run`.
        DivergenceError
            The next estimate overflows.
        """
        x1 = self._vector("x1", x1, self._n1)
        u = self._vector("u", u, self._m)
        y = self._vector("y", y, self.aug.p, allow_nan=True)
        mu = self._weights(x1, u, weights)
        xu = np.concatenate([x1, u])
        with np.errstate(all="ignore"):  # an overflow is refused below, not warned about
            y_hat = np.tensordot(mu, self._out, 1) @ xu
            x2 = np.tensordot(mu, self._alg, 1) @ xu
            innovation = y_hat - y
            innovation[np.isnan(innovation)] = 0.0
            x1_next = np.tensordot(mu, self._dyn, 1) @ np.concatenate([xu, innovation])
        if not (np.isfinite(x1_next).all() and np.isfinite(y_hat).all()
                and np.isfinite(x2).all()):
            raise DivergenceError("x1: the estimate overflows to inf or NaN in one step of "
                                  "eq. (17)")
        return x1_next, x2, y_hat, mu

    def run(self, u, y, x1_initial=None, weights=None) -> ObserverTrajectory:
        """Run eq. (17) over a whole record.

        Parameters
        ----------
        u : (N, m) inputs, finite.
        y : (N, p) measurements (NaN: not sampled; inf is refused).
        x1_initial : (n1,), optional
            ``X1h_0``, finite; zero by default.
        weights : (N, q), optional
            Measured-premise mode: weights per sample (e.g. from the true state), each row
            convex (eq. 5).

        Raises
        ------
        DimensionError
            Shapes of ``u``, ``y``, ``x1_initial`` or ``weights`` do not fit the model.
        SignalError
            NaN or inf in ``u`` or ``x1_initial``, inf in ``y``, weights (given or from the
            premise) that are not convex.
        DivergenceError
            The estimate overflows to inf or NaN (the first such sample is named).
        """
        u = self._signals("u", u, self._m)
        y = self._signals("y", y, self.aug.p, allow_nan=True)
        N = y.shape[0]
        if u.shape[0] != N:
            raise DimensionError(
                f"u, y: expected shapes ({N}, {self._m}) and ({N}, {self.aug.p}), "
                f"got {u.shape} and {y.shape}"
            )
        x = (np.zeros(self._n1) if x1_initial is None
             else np.atleast_1d(_record("x1_initial", x1_initial)).copy())
        if x.shape != (self._n1,):
            raise DimensionError(f"x1_initial: expected shape ({self._n1},), got {x.shape}")
        if weights is not None:
            weights = _weights_array("weights", weights)
            if weights.shape != (N, self.aug.q):
                raise DimensionError(f"weights: expected shape ({N}, {self.aug.q}), got "
                                     f"{weights.shape}")
            _raise_unless_convex(weights)
        return self._run(u, y, x, weights)

    def _signals(self, name: str, value, width: int, allow_nan: bool = False) -> np.ndarray:
        """A record (N, width); a 1-D record is one column."""
        arr = _record(name, value, allow_nan)
        if arr.ndim == 1:
            arr = arr[:, None]
        if arr.ndim != 2 or arr.shape[1] != width:
            raise DimensionError(
                f"u, y: {name} needs shape (N, {width}), got {np.shape(value)}")
        return arr

    def _run(self, u: np.ndarray, y: np.ndarray, x: np.ndarray, weights) -> ObserverTrajectory:
        """The loop of :meth:`run`: eq. (17) as :meth:`step` computes it, bit for bit, with
        the per-rule stacks flattened once (``mu @ stack`` instead of ``tensordot``) and
        the convexity of the weights checked once over the whole record."""
        if weights is None and self._record_loop is not None:
            X1, X2, Y, MU, x = self._record_loop(u, y, x)
            _raise_if_diverged(X1, Y, X2, x)
            _raise_unless_convex(MU)
            return ObserverTrajectory(x1=X1, x2=X2, y=Y, weights=MU, x1_next=x)
        N, q = y.shape[0], self.aug.q
        dyn, out, alg = (s.reshape(q, -1) for s in (self._dyn, self._out, self._alg))
        sd, so, sa = self._dyn.shape[1:], self._out.shape[1:], self._alg.shape[1:]
        X1 = np.zeros((N, self._n1))
        X2 = np.zeros((N, sa[0]))
        Y = np.zeros((N, so[0]))
        MU = np.zeros((N, q)) if weights is None else weights
        premise, done = self.premise, N
        with np.errstate(all="ignore"):  # an overflow is refused below, not warned about
            for k in range(N):
                X1[k] = x
                if weights is None:
                    mu = premise(x, u[k])
                    # fast path: a float64 (q,) array is checked for convexity below
                    if not (type(mu) is np.ndarray and mu.shape == (q,)
                            and mu.dtype == np.float64):
                        mu = _premise_row(mu, q, k)
                    MU[k] = mu
                    if not np.isfinite(MU[k]).all():
                        done = k + 1
                        break  # reported below, as step() would
                mu = MU[k]
                xu = np.concatenate([x, u[k]])
                Y[k] = (mu @ out).reshape(so) @ xu
                X2[k] = (mu @ alg).reshape(sa) @ xu
                innovation = Y[k] - y[k]
                innovation[np.isnan(innovation)] = 0.0
                x = (mu @ dyn).reshape(sd) @ np.concatenate([xu, innovation])
        _raise_if_diverged(X1[:done], Y[:done], X2[:done], x if done == N else None)
        if weights is None:  # given weights were checked by run()
            _raise_unless_convex(MU[:done])
        return ObserverTrajectory(x1=X1, x2=X2, y=Y, weights=MU, x1_next=x)


def _premise_row(value, q: int, k: int) -> np.ndarray:
    """What ``premise`` returned at sample ``k``, checked to be ``q`` real numbers."""
    if np.shape(value) != (q,):
        raise DimensionError(f"weights: the premise returned shape {np.shape(value)} at "
                             f"sample {k}, expected ({q},)")
    return _weights_array("weights", value)


def _raise_unless_convex(MU: np.ndarray) -> None:
    bad = ~_convex(MU)
    if bad.any():
        k = int(np.argmax(bad))
        raise SignalError(f"weights: must be convex (eq. 5), got {MU[k]} at sample {k}")


def _raise_if_diverged(X1, Y, X2, x_next) -> None:
    """``DivergenceError`` naming the first sample whose estimate is not finite."""
    rows = np.isfinite(X1).all(axis=1) & np.isfinite(Y).all(axis=1) & np.isfinite(X2).all(axis=1)
    if not rows.all():
        k = int(np.argmin(rows))
        raise DivergenceError(f"x1: the estimate overflows to inf or NaN at sample {k} "
                              "(unstable gains, or data far outside the model's range)")
    if x_next is not None and not np.isfinite(x_next).all():
        raise DivergenceError("x1: the estimate overflows to inf or NaN after the last sample")
