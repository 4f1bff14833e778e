"""Fuzzy fault-estimation observers for discrete-time Takagi-Sugeno singular models.

Plain mathematics (numpy, cvxpy): this package knows nothing of MuJoCo.
"""

from observer.exceptions import (
    AssumptionError,
    DimensionError,
    ModelError,
    ModelFileError,
    SynthesisError,
)
from observer.model import DescriptorTSModel

__all__ = [
    "AssumptionError",
    "DescriptorTSModel",
    "DimensionError",
    "ModelError",
    "ModelFileError",
    "SynthesisError",
]
