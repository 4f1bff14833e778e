"""The robot's mean-value (DMVT) vertices as a function of the region, and its certificates.

Structure assumed (docs/method.md section 9), and checked by :func:`check_mean_value_structure`
on the model actually built (from the MJCF), never taken as constants:

* two rules, the sector values ``rho = 0`` and ``rho = 1`` of ``sin(thl) = rho thl``
  (:data:`testbed.robot.ts_model.RHO`; a narrower ``[model] sector_rad`` has other rules,
  which the augmented model does not show: the callers refuse it,
  :func:`testbed.estimators.ts.narrow_sector_check`, ``certify_design``, ``testbed certify``);
* ``Rt``, ``Tt``, ``U`` the same in both rules, and ``Qt_2 - Qt_1`` non-zero only in the
  link angle's column (so ``Qt(rho) = Qt_1 + rho (Qt_2 - Qt_1)`` is affine in ``rho`` and
  the rules reproduce ``sin`` exactly: true for the Euler discretisation, not for ZOH).

Then observer (17) with weights from the estimate has the error
``e+ = (Qt(s) - sum_j mu_j(thl_hat) W_j Tt) e`` with ``s = cos(xi)``, ``xi`` between
``thl`` and ``thl_hat``; on ``|thl|, |thl_hat| <= theta_max`` (``theta_max <= pi``)
``s`` lies in ``[cos theta_max, 1]``, whose vertices give
``Qt(cos theta_max)`` and ``Qt(1) = Qt_2``: :func:`mean_value_vertices`.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections.abc import Callable, Mapping

import numpy as np

from observer import AugmentedModel, augmented_model
from observer.cache import cached, cached_certified_decay, file_digest, solver_versions
from observer.certify import ANY_DECAY, Certificate, largest_certified_region
from testbed.errors import BadInputError
from testbed.robot.parameters import STATE_NAMES, RobotParameters
from testbed.robot.premise import premise_from_estimate
from testbed.robot.ts_model import RHO, robot_ts_model

__all__ = [
    "DEFAULT_REGION_RAD",
    "MAX_REGION_RAD",
    "certificate_summary",
    "check_mean_value_structure",
    "mean_value_vertices",
    "method_data",
    "parameter_box_plant",
    "region_check",
    "worst_steady_bias",
]

#: The issue's default region: ``|thl| <= pi / 2``.
DEFAULT_REGION_RAD = math.pi / 2
#: Beyond ``pi`` the sector description of the rules fails (docs/method.md section 8).
MAX_REGION_RAD = math.pi
_LINK = STATE_NAMES.index("link_angle")
#: Entries of matrices built from the same numbers agree to rounding (~1e-16 relative).
_RTOL = 1e-12


def check_mean_value_structure(aug: AugmentedModel) -> None:
    """Refuse, with one line, a model for which the vertices below do not hold."""
    def same(M: np.ndarray) -> bool:
        return bool(np.allclose(M[1], M[0], rtol=_RTOL, atol=_RTOL * max(1.0, np.abs(M).max())))

    if tuple(RHO) != (0.0, 1.0) or aug.q != 2:
        raise BadInputError(f"meanvalue: needs the robot's two sector rules rho = 0, 1; got "
                            f"q = {aug.q}, rho = {RHO}")
    others = np.delete(aug.Qt[1] - aug.Qt[0], _LINK, axis=1)
    if not (same(aug.Rt) and same(aug.Tt) and same(aug.U)) or (
            np.abs(others).max() > _RTOL * max(1.0, np.abs(aug.Qt).max())):
        raise BadInputError(
            "meanvalue: the rules must differ only in the link angle's column of Qt (Rt, Tt, "
            "U shared) for the model to be affine in sin(thl); not so here (e.g. "
            "observer.discretisation = 'zoh'): use 'euler'")


def mean_value_vertices(aug: AugmentedModel, region_rad: float) -> np.ndarray:
    """``[Qt(cos region), Qt(1)]``, shape (2, n1, n1), for ``|thl|, |thl_hat| <= region``.

    ``Qt(s) = Qt_1 + s (Qt_2 - Qt_1)`` (rules ``rho = 0``, ``rho = 1``).
    """
    check_mean_value_structure(aug)
    if not 0.0 < region_rad <= MAX_REGION_RAD:
        raise BadInputError(f"region_rad: must lie in (0, pi], got {region_rad!r}")
    dQ = aug.Qt[1] - aug.Qt[0]
    return np.stack([aug.Qt[0] + math.cos(region_rad) * dQ, aug.Qt[1]])


def vertices_of_region(aug: AugmentedModel) -> Callable[[float], np.ndarray]:
    """:func:`mean_value_vertices` for this model as a function of the region."""
    check_mean_value_structure(aug)
    return lambda region: mean_value_vertices(aug, region)


def method_data(aug: AugmentedModel, method: str, region_rad: float | None) -> dict:
    """Extra keyword arguments of :func:`observer.synthesize` for ``method`` on the robot.

    ``meanvalue``: ``{"vertices": mean_value_vertices(aug, region)}`` (default region
    ``pi / 2``); every other method: ``{}``.
    """
    if method != "meanvalue":
        return {}
    region = DEFAULT_REGION_RAD if region_rad is None else region_rad
    return {"vertices": mean_value_vertices(aug, region)}


def certificate_summary(aug: AugmentedModel, gains: np.ndarray, *, region_rad: float,
                        beta: float, margin: float = 1e-4, any_decay: bool = True) -> dict:
    """The certificates of ``gains`` for the robot, as JSON.

    ``decay_on_region``: the best decay certified on ``|thl|, |thl_hat| <= region_rad``;
    ``region_at_beta``: the largest region with decay ``beta``; ``region_any_decay``
    (only with ``any_decay``): the largest region with some decay < 1.  Each search is a
    bisection of about 8-14 small LMI solves (about 0.5 s each search, uncontended).
    """
    vertices = vertices_of_region(aug)
    decay = cached_certified_decay(aug, gains, vertices(region_rad), region=region_rad,
                                   margin=margin)
    out = {"region_rad": float(region_rad), "beta": float(beta),
           "decay_on_region": _brief(decay),
           "region_at_beta": _brief(_largest_region(aug, gains, vertices, beta, margin))}
    if any_decay:
        out["region_any_decay"] = _brief(_largest_region(aug, gains, vertices, ANY_DECAY,
                                                         margin))
    return out


def _largest_region(aug: AugmentedModel, gains: np.ndarray,
                    vertices: Callable[[float], np.ndarray], beta: float,
                    margin: float) -> Certificate:
    """:func:`observer.certify.largest_certified_region` on :func:`mean_value_vertices`,
    through the on-disk cache (the key names this module's source, which defines the
    vertices)."""
    arrays = {f"aug.{k}": getattr(aug, k) for k in ("Qt", "Rt", "Mt", "N", "Tt", "U")}
    settings = {"vertices": "testbed.robot.certificates.mean_value_vertices",
                "vertices_source": file_digest(__file__), "beta": float(beta),
                "region_max": MAX_REGION_RAD, "margin": float(margin), "r": aug.r,
                "n_f": aug.n_f, **{f"version.{k}": v
                                   for k, v in solver_versions("CLARABEL").items()}}
    return cached("largest_certified_region", {**arrays, "gains": np.asarray(gains)},
                  settings, lambda: largest_certified_region(
                      aug, gains, vertices, beta, region_max=MAX_REGION_RAD, margin=margin))


def _brief(cert: Certificate) -> dict:
    d = cert.to_dict()
    d.pop("lyapunov")
    return d


def region_check(t: np.ndarray, link_angle: np.ndarray, link_angle_estimate: np.ndarray, *,
                 region_rad: float, after_s: float) -> dict:
    """Whether plant and estimate stayed in ``|thl|, |thl_hat| <= region`` after ``after_s``.

    Returns ``{"certified_region_ok": bool, "left_region_at_s": float or None}``.
    """
    t = np.asarray(t, dtype=float)
    outside = (t >= after_s) & ((np.abs(link_angle) > region_rad)
                                | (np.abs(link_angle_estimate) > region_rad))
    first = float(t[np.argmax(outside)]) if outside.any() else None
    return {"certified_region_ok": first is None, "left_region_at_s": first}


def parameter_box_plant(params: RobotParameters, scale_ranges: Mapping[str, tuple[float, float]],
                        **model_kwargs) -> dict[str, np.ndarray]:
    """The plant matrices of ``method = "robust"`` for a box of robot parameters.

    Parameters
    ----------
    params : RobotParameters
        The nominal parameters (the observer's model).
    scale_ranges : mapping
        Field of :class:`~testbed.robot.parameters.RobotParameters` -> ``(low, high)`` factors
        on its nominal value, e.g. ``{"stiffness": (0.9, 1.1), "mass": (0.95, 1.05)}``.
    **model_kwargs
        Passed to :func:`~testbed.robot.ts_model.robot_ts_model` (sample time, outputs, ...),
        the same as for the nominal model.

    Returns
    -------
    dict
        ``Qt, Rt, Tt, U`` of eq. (16) stacked over every rule of every corner of the box
        (``q 2^k`` matrices for ``k`` ranges; the model is affine in no parameter, so the
        corners are a finite sample of the box, exact only where the error is monotone).
    """
    fields = {f.name for f in dataclasses.fields(RobotParameters)}
    unknown = set(scale_ranges) - fields
    if unknown:
        raise BadInputError(f"scale_ranges: unknown parameter(s) {sorted(unknown)}; "
                            f"choose from {sorted(fields)}")
    names = sorted(scale_ranges)
    stacks: dict[str, list[np.ndarray]] = {k: [] for k in ("Qt", "Rt", "Tt", "U")}
    for corner in itertools.product(*(scale_ranges[n] for n in names)):
        scaled = dataclasses.replace(params, **{n: getattr(params, n) * f
                                                for n, f in zip(names, corner, strict=True)})
        aug = augmented_model(robot_ts_model(scaled, **model_kwargs))
        for key, rows in stacks.items():
            rows.extend(getattr(aug, key))
    return {key: np.stack(rows) for key, rows in stacks.items()}


def worst_steady_bias(aug: AugmentedModel, gains: np.ndarray, plant: dict[str, np.ndarray],
                      u: np.ndarray, faults: np.ndarray) -> dict:
    """The largest steady fault-estimate bias over the corners of :func:`parameter_box_plant`.

    Every corner's equilibrium is solved exactly (:func:`observer.steady_state_bias`, the
    plant's weights from its link angle, the observer's from its estimate).  Returns
    ``{"bias": per fault, "corner": index, "per_corner": list}``, JSON-ready.
    """
    from observer.bias import steady_state_bias  # only a scenario with a parameter box

    corners = len(plant["Qt"]) // aug.q
    per_corner = []
    for c in range(corners):
        rules = {k: v[c * aug.q:(c + 1) * aug.q] for k, v in plant.items()}
        e = steady_state_bias(aug, gains, rules, premise_from_estimate(np.zeros(aug.n1)), u,
                              faults, premise=premise_from_estimate,
                              plant_premise=premise_from_estimate)
        per_corner.append(e[aug.r:].tolist())
    worst = int(np.argmax([np.linalg.norm(b) for b in per_corner]))
    return {"bias": per_corner[worst], "corner": worst, "per_corner": per_corner}
