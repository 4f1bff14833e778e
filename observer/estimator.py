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
from observer.exceptions import DimensionError

__all__ = ["FuzzyObserver", "ObserverTrajectory", "PremiseFunction"]

#: ``premise(x1, u) -> weights``: rule weights (q,) from an augmented state and input.
PremiseFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]

_WEIGHT_TOL = 1e-9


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
        ``W_i``.
    premise : PremiseFunction
        Weights from ``(X1h_k, u_k)`` (unmeasured premise: the estimate is used).

    Notes
    -----
    A NaN in ``y_k`` means that channel was not sampled: its innovation is set to zero,
    so a fully missing sample is a pure prediction, and NaN never enters the state.
    """

    def __init__(self, aug: AugmentedModel, gains, premise: PremiseFunction):
        W = np.asarray(gains, dtype=float)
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

    def _weights(self, x1, u, weights):
        mu = self.premise(x1, u) if weights is None else weights
        mu = np.asarray(mu, dtype=float)
        if mu.shape != (self.aug.q,):
            raise DimensionError(f"weights: expected shape ({self.aug.q},), got {mu.shape}")
        if (not np.all(np.isfinite(mu)) or abs(mu.sum() - 1.0) > _WEIGHT_TOL
                or mu.min() < -_WEIGHT_TOL):
            raise ValueError(f"weights: must be convex (eq. 5), got {mu}")
        return mu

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
        """
        x1 = np.asarray(x1, dtype=float)
        u = np.atleast_1d(np.asarray(u, dtype=float))
        y = np.atleast_1d(np.asarray(y, dtype=float))
        mu = self._weights(x1, u, weights)
        xu = np.concatenate([x1, u])
        y_hat = np.tensordot(mu, self._out, 1) @ xu
        x2 = np.tensordot(mu, self._alg, 1) @ xu
        innovation = y_hat - y
        innovation[np.isnan(innovation)] = 0.0
        x1_next = np.tensordot(mu, self._dyn, 1) @ np.concatenate([xu, innovation])
        return x1_next, x2, y_hat, mu

    def run(self, u, y, x1_initial=None, weights=None) -> ObserverTrajectory:
        """Run eq. (17) over a whole record.

        Parameters
        ----------
        u : (N, m) inputs.
        y : (N, p) measurements (NaN: not sampled).
        x1_initial : (n1,), optional
            ``X1h_0``; zero by default.
        weights : (N, q), optional
            Measured-premise mode: weights per sample (e.g. from the true state).
        """
        u = np.asarray(u, dtype=float)
        y = np.asarray(y, dtype=float)
        if u.ndim == 1:
            u = u[:, None]
        if y.ndim == 1:
            y = y[:, None]
        N = y.shape[0]
        if u.shape != (N, self._m) or y.shape != (N, self.aug.p):
            raise DimensionError(
                f"u, y: expected shapes ({N}, {self._m}) and ({N}, {self.aug.p}), "
                f"got {u.shape} and {y.shape}"
            )
        x = np.zeros(self._n1) if x1_initial is None else np.asarray(x1_initial, float).copy()
        if x.shape != (self._n1,):
            raise DimensionError(f"x1_initial: expected shape ({self._n1},), got {x.shape}")
        return self._run(u, y, x, weights)

    def _run(self, u: np.ndarray, y: np.ndarray, x: np.ndarray, weights) -> ObserverTrajectory:
        """The loop of :meth:`run`: eq. (17) as :meth:`step` computes it, bit for bit, with
        the per-rule stacks flattened once (``mu @ stack`` instead of ``tensordot``) and
        the convexity of the weights checked once over the whole record."""
        N, q = y.shape[0], self.aug.q
        dyn, out, alg = (s.reshape(q, -1) for s in (self._dyn, self._out, self._alg))
        sd, so, sa = self._dyn.shape[1:], self._out.shape[1:], self._alg.shape[1:]
        X1 = np.empty((N, self._n1))
        X2 = np.empty((N, sa[0]))
        Y = np.empty((N, so[0]))
        MU = np.empty((N, q)) if weights is None else np.asarray(weights, dtype=float)
        if MU.shape != (N, q):
            raise DimensionError(f"weights: expected shape ({N}, {q}), got {MU.shape}")
        premise = self.premise
        for k in range(N):
            X1[k] = x
            if weights is None:
                MU[k] = premise(x, u[k])
                if not np.isfinite(MU[k]).all():
                    break  # reported below, as step() would
            mu = MU[k]
            xu = np.concatenate([x, u[k]])
            Y[k] = (mu @ out).reshape(so) @ xu
            X2[k] = (mu @ alg).reshape(sa) @ xu
            innovation = Y[k] - y[k]
            innovation[np.isnan(innovation)] = 0.0
            x = (mu @ dyn).reshape(sd) @ np.concatenate([xu, innovation])
        bad = ~(np.isfinite(MU).all(axis=1) & (np.abs(MU.sum(axis=1) - 1.0) <= _WEIGHT_TOL)
                & (MU.min(axis=1) >= -_WEIGHT_TOL))
        if bad.any():
            raise ValueError(f"weights: must be convex (eq. 5), got {MU[np.argmax(bad)]} at "
                             f"sample {int(np.argmax(bad))}")
        return ObserverTrajectory(x1=X1, x2=X2, y=Y, weights=MU, x1_next=x)
