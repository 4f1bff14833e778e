"""What feeds back into the controller: nothing, the injected faults, or an estimator.

Each source gives the controller ``(fa_hat_k, fs_hat_k)`` before ``u_k`` is computed, with
the information pattern of the estimators (docs/control.md, "Information pattern"):

* :class:`NoFeedback` (``accommodate = "none"``): zeros;
* :class:`InjectedFaults` (``"true"``): the faults acting at sample ``k``, ``fa_k`` and
  ``fs_k`` (a stuck sensor's whole deviation). No causal estimator can match it: it
  knows a step at the sample it happens, while ``y_k`` reveals ``fs_k`` only to the
  estimate of sample ``k + 1`` and ``fa_k`` later still. It is the bound on what
  accommodation can achieve, not an estimator;
* :class:`EstimatorFeedback` (an estimator): the fault rows of the one-step prediction
  ``x_{k|k-1}`` of an estimator driven through ``reset()``/``step()`` (the contract of
  :mod:`testbed.estimators.base`): it has seen ``u_0 .. u_{k-1}`` and ``y_0 .. y_{k-1}``
  and nothing of sample ``k``. After ``u_k`` and ``y_k`` exist, :meth:`observe` steps it.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from testbed.estimators.base import EstimatorFailure

__all__ = [
    "EstimatorFeedback",
    "FaultFeedback",
    "InjectedFaults",
    "NoFeedback",
    "SteppedEstimator",
]

#: Row of ``fa`` in an estimator's ``x = [thm, thl, wm, wl, fa, (fs)]`` (eqs. 14-16).
FA_ROW, FS_ROW = 4, 5


class SteppedEstimator(Protocol):
    """The part of the estimator contract the closed loop uses."""

    def reset(self) -> np.ndarray: ...

    def step(self, u_k: np.ndarray, y_k: np.ndarray) -> np.ndarray: ...


class FaultFeedback(Protocol):
    """A source of ``(fa_hat_k, fs_hat_k)`` for the controller."""

    #: True when an estimator steps between the physics samples (an interleaved loop).
    interleaved: bool

    def reset(self) -> None:
        """Before sample 0."""

    def estimate(self, k: int, injected: np.ndarray) -> tuple[float, float]:
        """``(fa_hat_k, fs_hat_k)`` before ``u_k``; ``injected`` is ``[fa_k, (fs_k)]``."""

    def observe(self, u_k: float, y_k: np.ndarray) -> None:
        """Sample ``k`` is complete: the applied ``u_k`` and the delivered ``y_k``."""


class NoFeedback:
    """``accommodate = "none"``: the controller is told no fault."""

    interleaved = False

    def reset(self) -> None:
        """Nothing to reset."""

    def estimate(self, k: int, injected: np.ndarray) -> tuple[float, float]:
        """Always ``(0, 0)``."""
        return 0.0, 0.0

    def observe(self, u_k: float, y_k: np.ndarray) -> None:
        """Nothing to learn."""


class InjectedFaults(NoFeedback):
    """``accommodate = "true"``: the faults acting at sample ``k`` (module docstring)."""

    def estimate(self, k: int, injected: np.ndarray) -> tuple[float, float]:
        """``(fa_k, fs_k)``, ``fs_k = 0`` without a sensor-fault channel."""
        return float(injected[0]), float(injected[1]) if injected.size > 1 else 0.0


class EstimatorFeedback:
    """An estimator in the loop: its ``x_{k|k-1}`` feeds back, then it steps on sample k.

    Parameters
    ----------
    estimator : SteppedEstimator
        Built on the observer's nominal model (never the plant).
    n_samples : int
        ``N``: :attr:`rows` keeps every ``x_{k|k-1}`` the controller was given.
    name : str
        How messages name it (its ``accommodate`` value).

    Raises
    ------
    EstimatorFailure
        From :meth:`reset`, :meth:`estimate` or :meth:`observe`: the estimator raised, or
        returned an estimate of the wrong shape or with a NaN or infinite fault row (the
        controller cannot use it); one line naming it and the sample.
    """

    interleaved = True

    def __init__(self, estimator: SteppedEstimator, n_samples: int, name: str = "") -> None:
        self.estimator = estimator
        self.name = name or type(estimator).__name__
        self._n = int(n_samples)
        self.rows: np.ndarray | None = None
        self._x = np.zeros(0)
        self._size = 0
        self._k = 0

    def _checked(self, call, *args) -> np.ndarray:
        where = f"estimator {self.name!r} in the loop, sample {self._k}"
        try:
            x = np.array(call(*args), dtype=float)
        except Exception as exc:  # whatever an estimator raises is its failure
            raise EstimatorFailure(f"{where}: raised {type(exc).__name__}: "
                                   f"{' '.join(str(exc).split())}") from None
        if x.ndim != 1 or x.size <= FA_ROW or (self._size and x.size != self._size):
            raise EstimatorFailure(f"{where}: returned shape {x.shape}, expected "
                                   f"({self._size or '4 + nf'},)")
        if not np.isfinite(x[FA_ROW:]).all():
            raise EstimatorFailure(f"{where}: its fault estimate is not finite: "
                                   f"{x[FA_ROW:]}")
        return x

    def reset(self) -> None:
        """``x_{0|-1}`` from the estimator's ``reset()``."""
        self._k, self._size = 0, 0
        self._x = self._checked(self.estimator.reset)
        self._size = self._x.size
        self.rows = np.full((self._n, self._size), np.nan)

    def estimate(self, k: int, injected: np.ndarray) -> tuple[float, float]:
        """The fault rows of ``x_{k|k-1}``."""
        self._k = k
        x = self._x
        self.rows[k] = x
        fs = float(x[FS_ROW]) if x.size > FS_ROW else 0.0
        return float(x[FA_ROW]), fs

    def observe(self, u_k: float, y_k: np.ndarray) -> None:
        """``x_{k+1|k} = step(u_k, y_k)``."""
        self._x = self._checked(self.estimator.step, np.array([u_k]), np.asarray(y_k, float))
