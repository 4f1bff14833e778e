"""The estimators of a run: the contract, the shipped ones and the registry.

:mod:`~testbed.estimators.base` (the contract: :class:`EstimatorContext`, :class:`Tunable`,
the :class:`Estimator` protocol, :class:`EstimatorBase`, :class:`EstimatorTrace`),
:mod:`~testbed.estimators.ts` (observer (17), ``ts``), :mod:`~testbed.estimators.ekf` and
:mod:`~testbed.estimators.kalman` (the baselines ``ekf``, ``kalman``),
:mod:`~testbed.estimators.noise_rule` (their shared ``Q``/``R`` and noise settings),
:mod:`~testbed.estimators.registry` (specs to classes: :func:`resolve`, :func:`make`,
:func:`run_estimator`), :mod:`~testbed.estimators.setup` (a scenario's estimators) and
:mod:`~testbed.estimators.conformance` (:func:`check`: does an estimator keep the contract).
"""

from typing import TYPE_CHECKING

from testbed.estimators.base import (
    Estimator,
    EstimatorBase,
    EstimatorContext,
    EstimatorError,
    EstimatorFailure,
    EstimatorTrace,
    Tunable,
)
from testbed.estimators.registry import SHIPPED, make, resolve, run_estimator

if TYPE_CHECKING:  # at run time: __getattr__
    from testbed.estimators.conformance import check

__all__ = [
    "SHIPPED",
    "Estimator",
    "EstimatorBase",
    "EstimatorContext",
    "EstimatorError",
    "EstimatorFailure",
    "EstimatorTrace",
    "Tunable",
    "check",
    "make",
    "resolve",
    "run_estimator",
]


def __getattr__(name: str):
    """:func:`check` on first use: a run checks no estimator's contract (PEP 562)."""
    if name == "check":
        from testbed.estimators.conformance import check

        return check
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
