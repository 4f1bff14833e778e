"""The estimator contract: what every estimator of a run is given, does and produces.

* :class:`EstimatorContext`: what an estimator is built from (the observer's *nominal*
  model, never the plant).
* :class:`Tunable`: one tunable setting (a float range, optionally log-scaled, or a choice).
* :class:`Estimator`: the protocol (``reset``, ``step``, ``run``), with the information
  pattern of the fuzzy observer's ``X1h_k`` (eq. 17): the estimate of sample ``k`` uses
  ``u_0 .. u_k`` and ``y_0 .. y_{k-1}`` (the one-step prediction ``x_{k|k-1}``).
* :class:`EstimatorBase`: a convenience base class whose ``run`` is the ``reset`` +
  ``step`` loop, and whose ``descriptor`` gives the accelerations from the nominal model.
* :class:`EstimatorTrace`: one estimator's signals over a run (what the metrics read).
* :class:`EstimatorError` (bad spec or settings, exit 2) and :class:`EstimatorFailure`
  (an estimator broke during a run, exit 1).

Rows of ``x`` are ``[thm, thl, wm, wl, fa, (fs)]``, the layout of ``X1`` in eq. (14)-(16).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from observer.model import DescriptorTSModel
from testbed.errors import BadInputError, RunFailedError
from testbed.robot.parameters import STATE_NAMES, RobotParameters
from testbed.robot.ts_model import continuous_dynamics

__all__ = [
    "N_MECH",
    "Estimator",
    "EstimatorBase",
    "EstimatorContext",
    "EstimatorError",
    "EstimatorFailure",
    "EstimatorTrace",
    "Tunable",
    "nominal_descriptor",
    "time_estimator",
]

#: Mechanical states ``[thm, thl, wm, wl]`` at the head of ``x``.
N_MECH = 4


class EstimatorError(BadInputError):
    """An estimator spec or its settings cannot be used (unknown name, not importable,
    not an estimator class, unknown setting): one line naming it; exit 2."""


class EstimatorFailure(RunFailedError):
    """An estimator raised, returned the wrong shape or NaN during a run; exit 1."""


@dataclass(frozen=True)
class EstimatorContext:
    """What every estimator is given: the observer's NOMINAL model, never the plant.

    Attributes
    ----------
    sample_time : float
        ``T`` (s).
    params : RobotParameters
        Nominal physical parameters (``[model].mjcf``).
    model : DescriptorTSModel
        The nominal T-S descriptor model (eq. 1).
    outputs : tuple of str
        Names of the sampled channels, in ``y``'s order.
    sensor_fault_output : str or None
        The channel ``fs`` adds to (None: no ``fs``).
    fault_names : tuple of str
        ``("fa",)`` or ``("fa", "fs")``.
    noise_std, quantisation : (p,) arrays
        Per channel, 0 if none.
    initial_estimate : (4 + nf,) array
        ``x_{0|-1}``, zero unless set (``observer.initial_estimate``).
    discretisation : str
        How ``model``'s rules were discretised (``"euler"`` or ``"zoh"``); an addition to
        the agreed contract, with a default.
    sector_rad : float
        The sector ``|thl| <= R`` ``model``'s rules describe (``[model] sector_rad``,
        :func:`testbed.robot.premise.sector_rho`); an addition with a default, ``pi``.
    """

    sample_time: float
    params: RobotParameters
    model: DescriptorTSModel
    outputs: tuple[str, ...]
    sensor_fault_output: str | None
    fault_names: tuple[str, ...]
    noise_std: np.ndarray
    quantisation: np.ndarray
    initial_estimate: np.ndarray
    discretisation: str = "euler"
    sector_rad: float = math.pi

    @property
    def n_state(self) -> int:
        """Length of ``x``: ``4 + nf``."""
        return N_MECH + len(self.fault_names)

    @property
    def n_outputs(self) -> int:
        """``p``, the number of sampled channels."""
        return len(self.outputs)


@dataclass(frozen=True)
class Tunable:
    """One tunable setting: a float range ``[low, high]`` (optionally log-scaled) or a
    choice among ``choices``."""

    low: float | None = None
    high: float | None = None
    log: bool = False
    choices: tuple | None = None

    def __post_init__(self) -> None:
        if self.choices is None:
            if self.low is None or self.high is None or not self.low <= self.high:
                raise ValueError(f"Tunable: needs low <= high or choices, got {self}")
            if self.log and self.low <= 0:
                raise ValueError(f"Tunable: a log range needs low > 0, got {self.low}")
        elif not self.choices:
            raise ValueError("Tunable: choices must not be empty")

    def contains(self, value) -> bool:
        """Whether ``value`` lies in the range (or among the choices)."""
        if self.choices is not None:
            return value in self.choices
        return isinstance(value, int | float) and self.low <= float(value) <= self.high


@runtime_checkable
class Estimator(Protocol):
    """An estimator of ``x = [thm, thl, wm, wl, fa, (fs)]`` (the layout of X1, eq. 14-16).

    Information pattern: the estimate of sample ``k`` uses ``u_0 .. u_k`` and
    ``y_0 .. y_{k-1}`` (one-step prediction ``x_{k|k-1}``), as the fuzzy observer's
    ``X1h_k`` (eq. 17).  Constructed as ``cls(context, **settings)``.
    """

    name: str
    tunables: ClassVar[Mapping[str, Tunable]]

    def reset(self) -> np.ndarray:
        """Start over; return ``x_{0|-1}``."""
        ...

    def step(self, u_k: np.ndarray, y_k: np.ndarray) -> np.ndarray:
        """Consume sample ``k`` (``y_k`` may hold NaN = dropped); return ``x_{k+1|k}``."""
        ...

    def run(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        """``(N, m), (N, p) -> (N, 4 + nf)``: rows ``x_{k|k-1}`` (equal to the loop)."""
        ...


def nominal_descriptor(context: EstimatorContext, x: np.ndarray, u: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``z = [thm, thl, wm, wl, am, al]`` and ``y`` predicted from rows ``x`` and ``u_k``.

    The accelerations are those of the nominal nonlinear ODE (docs/method.md section 8)
    at ``(x_k, u_k + fa_k)``, as the observer's ``X2h_k``; ``y`` selects the sampled
    channels of ``z`` and adds ``fs`` to the sensor-fault channel.
    """
    mech = x[:, :N_MECH]
    acc = continuous_dynamics(context.params, mech, u[:, 0], x[:, N_MECH])[:, 2:]
    z = np.concatenate([mech, acc], axis=1)
    y = z[:, [STATE_NAMES.index(o) for o in context.outputs]]
    if context.sensor_fault_output is not None:
        y[:, context.outputs.index(context.sensor_fault_output)] += x[:, N_MECH + 1]
    return z, y


class EstimatorBase:
    """Convenience base class: :meth:`run` is the :meth:`reset` + :meth:`step` loop.

    Subclasses set ``name`` and ``tunables``, store what they need in ``__init__``
    (calling ``super().__init__(context)``) and implement ``reset`` and ``step``.
    :meth:`descriptor` (the descriptor state and the predicted outputs from ``x``) uses
    the nominal nonlinear model; an estimator on another model may override it.
    """

    name: str = ""
    tunables: ClassVar[Mapping[str, Tunable]] = {}

    def __init__(self, context: EstimatorContext) -> None:
        self.context = context

    def reset(self) -> np.ndarray:
        """Start over; return ``x_{0|-1}``."""
        raise NotImplementedError

    def step(self, u_k: np.ndarray, y_k: np.ndarray) -> np.ndarray:
        """Consume sample ``k``; return ``x_{k+1|k}``."""
        raise NotImplementedError

    def run(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Rows ``x_{k|k-1}`` for ``k = 0 .. N-1``: ``reset`` then ``step`` per sample."""
        u, y = np.asarray(u, dtype=float), np.asarray(y, dtype=float)
        out = np.empty((y.shape[0], self.context.n_state))
        x = self.reset()
        for k in range(y.shape[0]):
            out[k] = x
            x = self.step(u[k], y[k])
        return out

    def descriptor(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(z_est (N, 6), y_pred (N, p))`` from rows ``x`` and ``u``
        (:func:`nominal_descriptor`)."""
        return nominal_descriptor(self.context, x, u)


@dataclass
class EstimatorTrace:
    """One estimator's signals over a run, one row per sample ``k`` (prediction k|k-1).

    Attributes
    ----------
    name : str
        The estimator's name in the run (``"ts"``, ``"ekf"``, ``"kalman"``, a user's).
    z_est : (N, 6) descriptor-state estimate ``[thm, thl, wm, wl, am, al]`` (the
        accelerations from the estimate and ``u_k``, as the observer's ``X2h_k``).
    f_est : (N, nf) fault estimates (``fa`` then ``fs``).
    y_pred : (N, p) predicted outputs.
    cost_per_sample_us : float
        Wall-clock time of the estimator's ``run`` over the record divided by ``N`` (µs).
    settings : dict, optional
        The settings it ran with, when it says (``effective_settings``).
    settings_source : str, optional
        Where its defaults came from, when it says (``settings_source``).
    loop : str, optional
        ``"compiled"`` or ``"numpy"``: the loop its ``run`` used, when it says (``loop``;
        :mod:`testbed.estimators.compiled`).
    """

    name: str
    z_est: np.ndarray
    f_est: np.ndarray
    y_pred: np.ndarray
    cost_per_sample_us: float
    settings: dict | None = None
    settings_source: str | None = None
    loop: str | None = None


def time_estimator(run, n_samples: int) -> tuple[object, float]:
    """Call ``run()`` once and return its result and the wall time per sample (µs)."""
    t0 = time.perf_counter()
    out = run()
    return out, (time.perf_counter() - t0) / max(n_samples, 1) * 1e6
