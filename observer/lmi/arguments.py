"""Checks of the arguments every LMI family shares: :func:`observer.synthesize` and
:func:`observer.lmi.lmi_blocks` both go through :func:`family_arguments`, so a bad argument
gives the same typed error (``observer.exceptions``) from either.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from observer.decomposition import AugmentedModel
from observer.exceptions import ArgumentTypeError, ModelError, ParameterError
from observer.lmi.core import outputs_common
from observer.validation import positive_number, real_array, unit_interval
from observer.vocabulary import METHODS, RELAXATIONS

__all__ = ["FamilyArguments", "choice", "family_arguments"]


@dataclass(frozen=True)
class FamilyArguments:
    """The checked arguments of an LMI family: method, decay, relaxation and its data."""

    method: str
    beta: float
    relaxation: str
    lipschitz_constant: float | None
    vertices: np.ndarray | None
    plant: dict[str, np.ndarray] | None


def family_arguments(aug, method, beta, relaxation, lipschitz_constant=None, vertices=None,
                     plant=None) -> FamilyArguments:
    """Every argument checked for ``method``; typed errors naming the field.

    ``meanvalue`` needs ``vertices``, ``robust`` a ``plant``, ``lipschitz`` a positive
    ``lipschitz_constant`` and ``Tt``, ``U`` common to the rules.
    """
    validate_aug(aug)
    method = choice("method", method, METHODS)
    if method == "meanvalue":
        vertices = validate_vertices(aug, vertices)
    elif vertices is not None:
        vertices = real_array("vertices", vertices)
    if method == "robust" or plant is not None:
        plant = validate_plant(aug, plant)
    beta = unit_interval("beta", beta)
    relaxation = choice("relaxation", relaxation, RELAXATIONS)
    if method == "lipschitz" and lipschitz_constant is None:
        raise ParameterError("lipschitz_constant: method 'lipschitz' needs a positive "
                             "constant, got None")
    if lipschitz_constant is not None:
        lipschitz_constant = positive_number("lipschitz_constant", lipschitz_constant)
    if method == "lipschitz" and not outputs_common(aug):
        raise ParameterError(
            "method: 'lipschitz' needs Tt_i and U_i common to all rules (then the "
            "premise mismatch does not depend on the gains); use 'l2' for this model"
        )
    return FamilyArguments(method, beta, relaxation, lipschitz_constant, vertices, plant)


def validate_vertices(aug: AugmentedModel, vertices) -> np.ndarray:
    """``meanvalue`` needs the vertex matrices ``Qt(s_v)``, shape (nv, n1, n1)."""
    shape = None if vertices is None else np.shape(vertices)
    V = None if vertices is None else real_array("vertices", vertices)
    if V is None or V.ndim != 3 or V.shape[0] < 1 or V.shape[1:] != (aug.n1, aug.n1):
        raise ParameterError(
            f"vertices: method 'meanvalue' needs the matrices Qt(s_v) of the premise's "
            f"vertices, shape (nv, {aug.n1}, {aug.n1}), got shape {shape}")
    return V


def validate_plant(aug: AugmentedModel, plant) -> dict[str, np.ndarray]:
    """``robust`` needs the plant's rule matrices ``Qt, Rt, Tt, U`` stacked over vertices."""
    from observer.lmi.robust import PLANT_KEYS  # the family's module: only with a plant

    if not isinstance(plant, dict) or set(plant) != set(PLANT_KEYS):
        raise ParameterError("plant: method 'robust' needs a dict of stacked plant matrices "
                         "with keys Qt, Rt, Tt, U (eq. 16)")
    plant = {k: real_array(f"plant.{k}", v) for k, v in plant.items()}
    nv = np.shape(plant["Qt"])[0] if np.ndim(plant["Qt"]) else 0
    want = {"Qt": (nv, aug.n1, aug.n1), "Rt": (nv, aug.n1, aug.m),
            "Tt": (nv, aug.p, aug.n1), "U": (nv, aug.p, aug.m)}
    for key, shape in want.items():
        if np.shape(plant[key]) != shape or not np.all(np.isfinite(plant[key])):
            raise ParameterError(f"plant: {key} needs finite values of shape {shape}, got "
                             f"{np.shape(plant[key])}")
    return plant


def choice(name: str, value, choices: tuple[str, ...]) -> str:
    if not isinstance(value, str):
        raise ArgumentTypeError(f"{name}: expected one of {', '.join(choices)}, got "
                                f"{type(value).__name__} {value!r:.40}")
    if value not in choices:
        raise ParameterError(f"{name}: must be one of {', '.join(choices)}, got {value!r:.40}")
    return value


def validate_aug(aug) -> None:
    """An :class:`AugmentedModel` whose arrays are (still) finite: no NaN reaches cvxpy."""
    if not isinstance(aug, AugmentedModel):
        raise ArgumentTypeError(f"aug: expected an AugmentedModel (observer."
                                f"augmented_model), got {type(aug).__name__}")
    for name in ("Qt", "Rt", "Mt", "N", "Tt", "U"):
        if not np.isfinite(getattr(aug, name)).all():
            raise ModelError(f"aug.{name}: contains NaN or infinite entries")
