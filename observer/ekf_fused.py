"""The EKF's sample in one pass when its output is linear, ``y = H x`` (a fixed-size path).

:class:`~observer.filters.ExtendedKalmanFilter` with a constant output matrix runs each
sample as one update and one prediction written with the matrix

    ``Z = [I - K H_s | K] = [I | 0] - K [H_s | -I]``   (``n x (n + p)``),

so that ``x+ = Z [x; y]`` and the Joseph form ``P+ = (I - K H) P (I - K H)' + K R K'``
is ``Z blockdiag(P, R) Z'``; the prediction is then

    ``x- = f(x+, u)``,  ``P- = (F Z) blockdiag(P, R) (F Z)' + Q``,

symmetrised as in :meth:`~observer.filters.ExtendedKalmanFilter.predict`.  It is the same
filter as the separate update and prediction (the Notes of the class), the products
grouped differently: the numbers agree to rounding, not bit for bit.  A channel that was
not sampled has a zero column in ``K`` (its ``y`` is read as 0); a sample with no channel
is a pure prediction (``Z = [I | 0]``).  The gain of up to three channels is computed from
the closed-form inverse of ``S = H_s P H_s' + R_ss`` (``np.linalg.inv`` above that):
numpy's per-call cost, not the arithmetic, is what a sample of a small filter costs.
"""

from __future__ import annotations

import numpy as np

from observer.exceptions import DivergenceError
from observer.filter_checks import _linearised

__all__: list[str] = []  # used by observer.filters

#: Priors whose diagonals :meth:`FusedLinearStep.run` copies out at once.
_BLOCK = 1024


def _singular() -> DivergenceError:
    return DivergenceError("update: the innovation covariance H P H' + R is singular (a "
                           "diverged covariance)")


def small_inverse(S: np.ndarray) -> np.ndarray:
    """``S^-1`` of a (p, p) innovation covariance; the adjugate for ``p <= 3``.

    Raises
    ------
    DivergenceError
        ``S`` is singular.
    """
    p = S.shape[0]
    if p > 3:
        try:
            return np.linalg.inv(S)
        except np.linalg.LinAlgError:
            raise _singular() from None
    try:
        if p == 1:
            return np.array([[1.0 / S.item()]])
        if p == 2:
            (a, b), (c, d) = S.tolist()
            r = 1.0 / (a * d - b * c)
            return np.array([[d * r, -b * r], [-c * r, a * r]])
        a, b, c, d, e, f, g, h, i = S.ravel().tolist()
        co0 = e * i - f * h
        co1 = f * g - d * i
        co2 = d * h - e * g
        r = 1.0 / (a * co0 + b * co1 + c * co2)
    except ZeroDivisionError:
        raise _singular() from None
    return np.array((co0 * r, (c * h - b * i) * r, (b * f - c * e) * r,
                     co1 * r, (a * i - c * g) * r, (c * d - a * f) * r,
                     co2 * r, (b * g - a * h) * r, (a * e - b * d) * r)).reshape(3, 3)


class FusedLinearStep:
    """One sample of the EKF with ``y = H x``: update and prediction (module docstring).

    Parameters
    ----------
    transition : LinearizedFunction
        ``(x, u) -> (f(x, u), df/dx)``.
    H : (p, n) the output matrix.
    Q, R : the process and measurement covariances.
    """

    def __init__(self, transition, H: np.ndarray, Q: np.ndarray, R: np.ndarray) -> None:
        p, n = H.shape
        self.transition, self.H, self.Q, self.R = transition, H, Q, R
        self.n, self.p = n, p
        self._Ht = np.ascontiguousarray(H.T)
        self._Zc = np.eye(n, n + p)                              # [I | 0]
        self._Hz = np.concatenate([H, -np.eye(p)], axis=1)      # [H | -I]
        self._B = np.zeros((n + p, n + p))                      # blockdiag(P, R)
        self._B[n:, n:] = R
        self._shapes = ((n,), (n, n))

    def gain(self, P: np.ndarray, sampled: np.ndarray | None) -> np.ndarray:
        """``Z = [I - K H_s | K]`` for the channels ``sampled`` (None: all of them)."""
        if sampled is None:
            HP = self.H.dot(P)
            S = HP.dot(self._Ht)
            S += self.R
            return self._Zc - HP.T.dot(small_inverse(S)).dot(self._Hz)
        if not sampled.any():
            return self._Zc
        Hs = self.H[sampled]
        HP = Hs.dot(P)
        S = HP.dot(Hs.T) + self.R[np.ix_(sampled, sampled)]
        K = np.zeros((self.n, self.p))
        K[:, sampled] = HP.T.dot(small_inverse(S))
        return self._Zc - K.dot(self._Hz)

    def advance(self, Z: np.ndarray, xy: np.ndarray, P: np.ndarray, u: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray]:
        """``(x-, P-)`` of the next sample from ``Z``, ``xy = [x; y]`` (unsampled
        channels 0) and the prior ``P``."""
        result = self.transition(Z.dot(xy), u)
        try:
            x_next, F = result
            checked = (type(x_next) is np.ndarray and type(F) is np.ndarray
                       and x_next.shape == self._shapes[0] and F.shape == self._shapes[1])
        except (TypeError, ValueError):
            checked = False
        if not checked:  # not two float arrays of the right shapes: convert or refuse
            x_next, F = _linearised("transition", result, self.n, self.n)
        M = F.dot(Z)
        B = self._B
        B[: self.n, : self.n] = P
        P_next = M.dot(B).dot(M.T)
        P_next += self.Q
        P_sym = P_next + P_next.T
        P_sym *= 0.5  # 0.5 (P + P') as predict() does, without one more array
        return x_next, P_sym

    def step(self, x: np.ndarray, P: np.ndarray, u: np.ndarray, y: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray]:
        """One sample from ``x_{k|k-1}``, ``P_{k|k-1}``: ``(x_{k+1|k}, P_{k+1|k})``."""
        sampled = np.isfinite(y)
        xy = np.concatenate([x, np.where(sampled, y, 0.0)])
        return self.advance(self.gain(P, None if sampled.all() else sampled), xy, P, u)

    def run(self, u: np.ndarray, y: np.ndarray, x: np.ndarray, P: np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(X, Y, Pd, x_N)`` over a record: :meth:`step` sample by sample, bit for bit.

        The loop is :meth:`gain` (all channels sampled: written out here) and
        :meth:`advance` with their attribute look-ups and calls taken out of it: the same
        numpy operations on the same arrays, in the same order (a test)."""
        N, n = y.shape[0], self.n
        sampled = np.isfinite(y)
        full = sampled.all(axis=1).tolist()
        XY = np.zeros((N + 1, n + self.p))  # row k: [x_{k|k-1}, y_k (unsampled: 0)]
        XY[:N, n:] = np.where(sampled, y, 0.0)
        XY[0, :n] = x
        Pd = np.empty((N, n))
        H, Ht, R, Zc, Hz, B, Q = self.H, self._Ht, self.R, self._Zc, self._Hz, self._B, self.Q
        transition, (x_shape, F_shape), priors = self.transition, self._shapes, []
        for k in range(N):
            priors.append(P)  # their diagonals in blocks, below: not one copy a sample
            if len(priors) == _BLOCK:
                Pd[k + 1 - _BLOCK : k + 1] = np.diagonal(np.array(priors), axis1=1, axis2=2)
                priors = []
            if full[k]:  # gain(P, None)
                HP = H.dot(P)
                S = HP.dot(Ht)
                S += R
                Z = Zc - HP.T.dot(small_inverse(S)).dot(Hz)
            else:
                Z = self.gain(P, sampled[k])
            result = transition(Z.dot(XY[k]), u[k])  # advance(Z, XY[k], P, u[k])
            try:
                x, F = result
                checked = (type(x) is np.ndarray and type(F) is np.ndarray
                           and x.shape == x_shape and F.shape == F_shape)
            except (TypeError, ValueError):
                checked = False
            if not checked:
                x, F = _linearised("transition", result, n, n)
            M = F.dot(Z)
            B[:n, :n] = P
            P = M.dot(B).dot(M.T)
            P += Q
            P = P + P.T
            P *= 0.5
            XY[k + 1, :n] = x
        if priors:
            Pd[N - len(priors):] = np.diagonal(np.array(priors), axis1=1, axis2=2)
        X = XY[:N, :n].copy()
        return X, X.dot(self._Ht), Pd, x
