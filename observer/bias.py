"""Steady-state fault-estimate bias of fixed gains when the plant is not the model.

For constant input ``u``, constant faults and constant rule weights (an equilibrium), the
plant settles at ``X1 = Qt^p X1 + Rt^p u`` and observer (17) on the nominal model at its
fixed point ``X1h = Qt X1h + Rt u - W (Tt X1h + U u - y)`` with ``y = Tt^p X1 + U^p u``.
Both are linear equations: the bias ``X1h - X1`` is exact (no bound), and its fault part
is what a mismatch sweep measures after the transient.  Compare with the ``robust`` LMI's
``kappa |w|``, a bound over every signal, not only equilibria.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from observer.decomposition import AugmentedModel
from observer.estimator import _convex
from observer.exceptions import ModelError, ParameterError
from observer.lmi.arguments import validate_plant
from observer.validation import real_array

__all__ = ["steady_state_bias"]


def _blend(weights: np.ndarray, stack: np.ndarray) -> np.ndarray:
    return np.einsum("i,i...->...", weights, stack)


def steady_state_bias(aug: AugmentedModel, gains: np.ndarray, plant: dict[str, np.ndarray],
                      weights: np.ndarray, u: np.ndarray, faults: np.ndarray, *,
                      premise: Callable[[np.ndarray], np.ndarray] | None = None,
                      plant_premise: Callable[[np.ndarray], np.ndarray] | None = None,
                      iterations: int = 50) -> np.ndarray:
    """``X1h - X1`` at the equilibrium of plant and observer (eq. 16-17).

    Parameters
    ----------
    aug : AugmentedModel
        The observer's (nominal) model.
    gains : ndarray (q, n1, p)
    plant : dict of ndarray
        ``Qt, Rt, Tt, U`` of the plant's ``q`` rules (one parameter vertex).
    weights : ndarray (q,)
        The plant's rule weights at the equilibrium (and the observer's, without
        ``premise``).
    premise : callable ``X1h -> weights``, optional
        The observer's weights from its estimate (eq. 17); the fixed point is then found
        by iterating the linear solve on the weights (``iterations`` at most, stopping at
        a change below 1e-14).
    plant_premise : callable ``X1 -> weights``, optional
        The plant's weights from its own state, iterated the same way from ``weights``.
    u : ndarray (m,)
    faults : ndarray (n_f,)

    Returns
    -------
    ndarray (n1,)
        The steady estimation error; its last ``n_f`` entries are the fault-estimate bias.

    Raises
    ------
    ParameterError, ArgumentTypeError
        A bad argument (shapes, NaN, non-convex weights, a plant without Qt, Rt, Tt, U).
    ModelError
        The plant has no unique equilibrium with these faults (``I - Q^p`` singular), or
        the observer's fixed point is not unique.
    """
    gains, plant, weights, u, faults = _checked(aug, gains, plant, weights, u, faults)
    x1 = _plant_equilibrium(aug.r, plant, weights, u, faults)
    for _ in range(iterations if plant_premise is not None else 0):
        previous, x1 = x1, _plant_equilibrium(aug.r, plant, plant_premise(x1), u, faults)
        if np.abs(x1 - previous).max() < 1e-14 * max(1.0, np.abs(x1).max()):
            break
    weights = weights if plant_premise is None else plant_premise(x1)
    y = _blend(weights, plant["Tt"]) @ x1 + _blend(weights, plant["U"]) @ u
    x1h = _observer_fixed_point(aug, gains, weights, u, y)
    for _ in range(iterations if premise is not None else 0):
        previous, x1h = x1h, _observer_fixed_point(aug, gains, premise(x1h), u, y)
        if np.abs(x1h - previous).max() < 1e-14 * max(1.0, np.abs(x1h).max()):
            break
    return x1h - x1


def _checked(aug, gains, plant, weights, u, faults) -> tuple:
    """The arguments as finite real arrays of the model's shapes (typed errors): the plant
    as :func:`observer.synthesize` checks it for ``robust``, with ``q`` rules."""
    plant = validate_plant(aug, plant)
    if len(plant["Qt"]) != aug.q:
        raise ParameterError(f"plant: needs the q = {aug.q} rules of one vertex, got "
                             f"{len(plant['Qt'])}")
    gains = real_array("gains", gains)
    if gains.shape != (aug.q, aug.n1, aug.p):
        raise ParameterError(f"gains: need shape {(aug.q, aug.n1, aug.p)}, got {gains.shape}")
    weights = real_array("weights", weights)
    if weights.shape != (aug.q,) or not _convex(weights):
        raise ParameterError(f"weights: need {aug.q} convex weights (eq. 5), got {weights}")
    u, faults = real_array("u", u), real_array("faults", faults)
    if u.shape != (aug.m,) or faults.shape != (aug.n1 - aug.r,):
        raise ParameterError(f"u, faults: need shapes ({aug.m},) and ({aug.n1 - aug.r},), "
                             f"got {u.shape} and {faults.shape}")
    return gains, plant, weights, u, faults


def _plant_equilibrium(r: int, plant: dict[str, np.ndarray], weights: np.ndarray,
                       u: np.ndarray, faults: np.ndarray) -> np.ndarray:
    """``X1 = [z; f]`` with ``(I - Q) z = R u + S f`` on the plant's differential part."""
    Qp, Rp = _blend(weights, plant["Qt"]), _blend(weights, plant["Rt"])
    try:
        z = np.linalg.solve(np.eye(r) - Qp[:r, :r], Rp[:r] @ u + Qp[:r, r:] @ faults)
    except np.linalg.LinAlgError:
        raise ModelError("steady_state_bias: the plant has no unique equilibrium "
                         "(I - Q singular, e.g. no gravity stiffness)") from None
    return np.concatenate([z, faults])


def _observer_fixed_point(aug: AugmentedModel, gains: np.ndarray, weights: np.ndarray,
                          u: np.ndarray, y: np.ndarray) -> np.ndarray:
    """``X1h = Qt X1h + Rt u - W (Tt X1h + U u - y)`` with the blended matrices."""
    W, Qt, Tt = _blend(weights, gains), _blend(weights, aug.Qt), _blend(weights, aug.Tt)
    Rt, U = _blend(weights, aug.Rt), _blend(weights, aug.U)
    try:
        return np.linalg.solve(np.eye(aug.n1) - Qt + W @ Tt, Rt @ u - W @ (U @ u - y))
    except np.linalg.LinAlgError:
        raise ModelError("steady_state_bias: the observer's fixed point is not unique") from None
