"""Exception types of the observer package.

They subclass the built-in exceptions so that callers who only know ``ValueError``
still catch them, as ``control.exception.ControlDimension`` does in python-control.
"""

from __future__ import annotations

__all__ = [
    "AssumptionError",
    "DimensionError",
    "ModelError",
    "ModelFileError",
    "SynthesisError",
]


class ModelError(ValueError):
    """A descriptor T-S model is not of the class of eq. (1)-(3)."""


class DimensionError(ModelError):
    """Matrices of a model have inconsistent shapes."""


class AssumptionError(ModelError):
    """A structural assumption (E of the stated form, A22 invertible, Assumption 1) fails."""


class ModelFileError(ModelError):
    """A model file cannot be read or does not describe a valid model."""


class SynthesisError(RuntimeError):
    """An LMI problem could not be built or solved at all (not: found infeasible)."""
