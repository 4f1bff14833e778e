"""The robot's premise: the sector nonlinearity ``sin(x) = rho(x) x`` and its rule weights.

:func:`sector_weights` (from the true link angle), :func:`premise_from_estimate` (eq. 17,
from the estimate, projected onto the convex set), :func:`sector_ok` and the Lipschitz
constant of the premise mismatch (:func:`premise_mismatch_lipschitz`).

The sector is ``|x| <= R`` (``[model] sector_rad``, default ``pi``): there
``rho(x) = sin(x)/x`` lies in ``[sinc R, 1]`` (``sinc R = sin(R)/R``, taken as exactly 0 at
``R = pi``), the two rules are ``rho = sinc R`` and ``rho = 1`` (:func:`sector_rho`) and
``mu_2 = (rho(x) - sinc R) / (1 - sinc R)`` (docs/method.md section 8).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from testbed.robot.parameters import STATE_NAMES

__all__ = [
    "SINC_LIPSCHITZ",  # noqa: F822 (the module's __getattr__, computed on first use)
    "premise_from_estimate",
    "premise_mismatch_lipschitz",
    "sector_ok",
    "sector_premise",
    "sector_rho",
    "sector_weights",
]


def sector_rho(sector_rad: float = math.pi) -> tuple[float, float]:
    """The rule values ``(rho_1, rho_2) = (sin(R)/R, 1)`` of the sector ``|thl| <= R``.

    ``rho(x) = sin(x)/x`` decreases from 1 to ``sin(R)/R`` on ``[0, R]`` (``0 < R <= pi``),
    so ``sin(x) = rho(x) x`` with ``rho(x)`` in ``[rho_1, 1]`` there.  At ``R = pi``
    ``rho_1`` is exactly 0 (the paper's rules), not the rounding ``sin(pi)/pi ~ 4e-17``.

    Raises
    ------
    ValueError
        ``R`` not in ``(0, pi]``.
    """
    R = float(sector_rad)
    if not 0.0 < R <= math.pi:
        raise ValueError(f"model.sector_rad: must lie in (0, pi], got {sector_rad!r}")
    return (0.0 if R == math.pi else math.sin(R) / R, 1.0)


def sector_weights(link_angle, sector_rad: float = math.pi) -> np.ndarray:
    """Membership functions of the sector nonlinearity ``sin(x) = rho(x) x``.

    ``mu_2 = (sin(x)/x - rho_1) / (1 - rho_1)`` (``sin(x)/x`` computed as
    ``np.sinc(x/pi)``, 1 at ``x = 0``; ``rho_1`` of :func:`sector_rho`, 0 for the default
    ``R = pi``, when ``mu_2 = sin(x)/x``) and ``mu_1 = 1 - mu_2``, so
    ``(mu_1 rho_1 + mu_2 rho_2) x = sin(x)`` exactly.  The weights are convex (each in
    ``[0, 1]``) only while ``|x| <= R`` (see :func:`sector_ok`); outside they are returned
    unclipped.

    Parameters
    ----------
    link_angle : float or array_like
        Premise variable ``thl`` (rad), any shape.
    sector_rad : float
        The sector's half-width ``R`` (``[model] sector_rad``).

    Returns
    -------
    ndarray, shape (..., 2)
        ``[mu_1, mu_2]`` along the last axis.
    """
    x = np.asarray(link_angle, dtype=float)
    lo = sector_rho(sector_rad)[0]
    mu2 = (np.sinc(x / np.pi) - lo) / (1.0 - lo)  # exact (x - 0) / 1 at R = pi
    return np.stack([1.0 - mu2, mu2], axis=-1)


def premise_from_estimate(x1, u=None, sector_rad: float = math.pi) -> np.ndarray:
    """Rule weights from the augmented estimate ``X1 = [Z1; f]`` (eq. 17: ``mu_i(wh_k)``).

    The premise is the link angle, the second entry of ``X1``; ``u`` does not enter it (it
    is accepted to match the general premise ``wh = (X1h, u)``).  Unlike
    :func:`sector_weights`, the weights are projected onto the convex set (``mu_2`` clipped
    to ``[0, 1]``): an *estimate* may leave the sector during a transient, and the observer
    (17) needs convex weights (eq. 5).  Inside the sector the two functions agree exactly.

    Parameters
    ----------
    x1 : array_like, shape (..., r + n_f)
    u : array_like, optional
    sector_rad : float
        The sector's half-width ``R`` (:func:`sector_rho`; bind it with
        :func:`sector_premise`).

    Returns
    -------
    ndarray, shape (..., 2)
        ``[1 - mu_2, mu_2]`` with ``mu_2 = clip((sin(x)/x - rho_1) / (1 - rho_1), 0, 1)``,
        ``x = x1[..., 1]``.
    """
    x1 = np.asarray(x1, dtype=float)
    lo = 0.0 if sector_rad == math.pi else sector_rho(sector_rad)[0]  # once per step: cheap
    if x1.ndim == 1:  # one estimate per observer step: the same operations on a scalar
        y = x1[1] / np.pi
        t = np.pi * (y if y != 0 else 1.0e-20)  # as np.sinc: sin(pi y) / (pi y)
        mu2 = min(max((np.sin(t) / t - lo) / (1.0 - lo), 0.0), 1.0)
        return np.array((1.0 - mu2, mu2))
    mu2 = np.clip((np.sinc(x1[..., 1] / np.pi) - lo) / (1.0 - lo), 0.0, 1.0)
    return np.stack([1.0 - mu2, mu2], axis=-1)


def sector_premise(sector_rad: float = math.pi):
    """``premise(x1, u)`` of :func:`premise_from_estimate` on the sector ``|thl| <= R``
    (the function itself at ``R = pi``)."""
    sector_rho(sector_rad)  # checked now, not at the first step
    if float(sector_rad) == math.pi:
        return premise_from_estimate
    return functools.partial(premise_from_estimate, sector_rad=float(sector_rad))


def sector_ok(link_angle, sector_rad: float = math.pi) -> bool:
    """Whether the sector ``rho(thl) in [rho_1, 1]`` holds: ``|thl| <= R`` everywhere
    (``R = sector_rad``, default ``pi``).

    ``NaN`` counts as outside the sector.
    """
    x = np.asarray(link_angle, dtype=float)
    return bool(np.all(np.abs(x) <= sector_rad))


@functools.cache
def _sinc_lipschitz() -> float:
    """``max_x |d/dx (sin x / x)|``, the global Lipschitz constant of ``mu_2`` (~0.4362).

    The derivative ``(x cos x - sin x) / x^2`` is largest in magnitude at ``x ~ 2.08`` and
    decays like ``1/x`` beyond, so a fine grid on ``[0, 20]`` finds the maximum.
    Clipping ``mu_2`` to ``[0, 1]`` (:func:`premise_from_estimate`) does not increase it.
    """
    x = np.linspace(1e-6, 20.0, 400_001)
    return float(np.max(np.abs((x * np.cos(x) - np.sin(x)) / x**2)))


def __getattr__(name: str) -> float:
    """:data:`SINC_LIPSCHITZ`, computed on first use and kept (a 400 001-point grid: not at
    import, which every run pays and few runs need)."""
    if name == "SINC_LIPSCHITZ":
        value = globals()["SINC_LIPSCHITZ"] = _sinc_lipschitz()  # once, as if at import
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def premise_mismatch_lipschitz(aug, link_angle_bound: float) -> float:
    """Lipschitz constant ``ell`` of the robot's premise mismatch on ``|thl| <= bound``.

    With weights from the estimate, the error dynamics (27) carry the mismatch
    ``Delta = (mu_2(thl_hat) - mu_2(thl)) (Qt_2 - Qt_1) X1`` (the robot's ``Rt``, ``Tt``
    and ``U`` are the same in both rules).  For the Euler model ``Qt_2 - Qt_1`` has one
    non-zero column, the link angle's, so ``|Delta| <= L_mu |gamma_thl| |d| |thl|`` with
    ``d`` that column and ``L_mu`` = :data:`SINC_LIPSCHITZ`: on ``|thl| <= bound``,
    ``|Delta| <= ell |gamma1|`` with ``ell = L_mu |d| bound``.

    Parameters
    ----------
    aug : observer.AugmentedModel
        The robot's augmented model (two rules).
    link_angle_bound : float
        The region: the true link angle stays within ``+-link_angle_bound`` (rad).

    Raises
    ------
    ValueError
        The model is not of that form (e.g. the ZOH discretisation, where ``Qt_2 - Qt_1``
        has more than one non-zero column).
    """
    if aug.q != 2:
        raise ValueError(f"premise_mismatch_lipschitz: needs the two-rule robot, got q = {aug.q}")
    dQ = aug.Qt[1] - aug.Qt[0]
    col = STATE_NAMES.index("link_angle")
    others = np.delete(dQ, col, axis=1)
    if np.abs(others).max() > 1e-12 or not (
        np.allclose(aug.Rt[1], aug.Rt[0]) and np.allclose(aug.Tt[1], aug.Tt[0])
        and np.allclose(aug.U[1], aug.U[0])
    ):
        raise ValueError(
            "observer.method: 'lipschitz' is derived for the Euler robot model, where the "
            "rules differ only in the gravity term on the link angle; use discretisation = "
            "'euler' or method 'l2'"
        )
    if not link_angle_bound > 0:
        raise ValueError(f"link_angle_bound: must be positive, got {link_angle_bound!r}")
    return _sinc_lipschitz() * float(np.linalg.norm(dQ[:, col])) * float(link_angle_bound)
