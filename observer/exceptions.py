"""Exception types of the observer package.

They subclass the built-in exceptions so that callers who only know ``ValueError``
still catch them, as ``control.exception.ControlDimension`` does in python-control.
Every one of them is also an :class:`ObserverError`, so a caller can catch "anything this
package refuses" in one clause::

    ObserverError
    ├── ModelError (ValueError)            a model is not of the class of eq. (1)-(3)
    │   ├── DimensionError                 shapes do not agree
    │   ├── AssumptionError                E, A22 or Assumption 1 fails
    │   └── ModelFileError                 a model file is unreadable or invalid
    ├── ParameterError (ValueError)        a design or run argument is out of its domain
    │   └── SignalError                    a record (u, y, initial estimate, weights) is bad
    ├── ArgumentTypeError (TypeError)      an argument of the wrong kind altogether
    ├── DivergenceError (FloatingPointError)  an estimate left the floating-point range
    └── SynthesisError (RuntimeError)      an LMI problem could not be built or solved
"""

from __future__ import annotations

__all__ = [
    "ArgumentTypeError",
    "AssumptionError",
    "DimensionError",
    "DivergenceError",
    "ModelError",
    "ModelFileError",
    "ObserverError",
    "ParameterError",
    "SignalError",
    "SynthesisError",
]


class ObserverError(Exception):
    """Base of every error the observer package raises on purpose."""


class ModelError(ObserverError, ValueError):
    """A descriptor T-S model is not of the class of eq. (1)-(3)."""


class DimensionError(ModelError):
    """Matrices of a model, or signals given to it, have inconsistent shapes."""


class AssumptionError(ModelError):
    """A structural assumption (E of the stated form, A22 invertible, Assumption 1) fails."""


class ModelFileError(ModelError):
    """A model file cannot be read or does not describe a valid model."""


class ParameterError(ObserverError, ValueError):
    """A design or run argument (``beta``, ``margin``, ``solver``, gains, covariances, ...)
    is outside its domain; the message names the argument."""


class SignalError(ParameterError):
    """A record given to an estimator is unusable: NaN or inf where a number is needed
    (NaN in ``y`` is allowed and means "not sampled"), or rule weights that are not convex
    (eq. 5)."""


class ArgumentTypeError(ObserverError, TypeError):
    """An argument is not of the kind asked for at all (a string for a number, a mapping
    for a matrix, something else than an :class:`~observer.AugmentedModel`)."""


class DivergenceError(ObserverError, FloatingPointError):
    """An estimate overflowed to inf or NaN from finite data (unstable gains or a model
    far outside its range): no NaN is returned silently."""


class SynthesisError(ObserverError, RuntimeError):
    """An LMI problem could not be built or solved at all (not: found infeasible)."""
