"""The words the observer design is configured with, in one place.

The synthesis methods, the sum relaxations and the discretisations, as ``Literal`` types
for the scenario schema and as tuples for the CLI.  This module imports nothing heavy
(no cvxpy, no numpy), so the CLI can build ``--help`` from it.
"""

from __future__ import annotations

from typing import Literal, get_args

__all__ = [
    "DISCRETISATIONS",
    "METHODS",
    "RELAXATIONS",
    "Discretisation",
    "Method",
    "Relaxation",
]

#: LMI families of :func:`observer.synthesize` (see :mod:`observer.lmi`).
Method = Literal["paper", "decay", "l2", "meanvalue", "robust", "lipschitz", "noise",
                 "separation", "kalman_gains"]
#: Sum relaxation over the rule pairs ``(j, h)``: none, or Tanaka-Wang.
Relaxation = Literal["none", "tanaka-wang"]
#: Discretisation of the robot's continuous dynamics into the T-S rules.
Discretisation = Literal["euler", "zoh"]

METHODS: tuple[str, ...] = get_args(Method)
RELAXATIONS: tuple[str, ...] = get_args(Relaxation)
DISCRETISATIONS: tuple[str, ...] = get_args(Discretisation)
