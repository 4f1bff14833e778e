"""A threshold for a target false-alarm rate from fault-free window maxima (pure numpy/scipy).

The calibration (``docs/diagnosis.md``, "Calibration") cuts every fault-free member, after
its arming time, into windows of ``L`` seconds and takes in each the largest persistent
level ``m_j = max_k min(s_{k-N+1..k})`` (:func:`testbed.diagnosis.detection.persistent_level`):
window ``j`` raises an alarm iff ``m_j > tau``. A target rate ``lambda`` per hour is, for
alarms that arrive as a Poisson process, the per-window probability

    p = 1 - exp(-lambda L / 3600),

so ``tau`` is the ``1 - p`` quantile of the distribution of ``m``. With ``n`` windows an
empirical quantile needs ``n p >> 1`` (for 1/h and 10 s windows, thousands of windows:
tens of simulated hours); the Gumbel method extrapolates instead: the maximum of many
weakly dependent light-tailed samples is approximately Gumbel distributed,
``P(m <= x) = exp(-exp(-(x - mu) / beta))``, so

    tau = mu - beta ln(-ln(1 - p))

with ``mu, beta`` fitted by maximum likelihood to the ``n`` maxima. Assumptions: the
windows are independent and identically distributed (stationary operation, windows much
longer than the estimators' memory) and the tail is Gumbel (not heavier).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["METHODS", "fit_threshold", "per_window_probability"]

METHODS = ("gumbel", "empirical")


def per_window_probability(rate_per_hour: float, window_s: float) -> float:
    """``p = 1 - exp(-lambda L / 3600)``: the chance that a window holds an alarm."""
    return -math.expm1(-rate_per_hour * window_s / 3600.0)


def _gumbel_fit(m: np.ndarray) -> tuple[float, float]:
    """Maximum-likelihood ``(mu, beta)`` of a Gumbel (maxima) distribution; ``beta = 0``
    when the sample has (numerically) no spread."""
    spread = float(np.std(m))
    if spread <= 1e-12 * max(1.0, float(np.max(np.abs(m)))):
        return float(np.mean(m)), 0.0
    from scipy import stats

    mu, beta = stats.gumbel_r.fit(m)
    return float(mu), float(beta)


def fit_threshold(maxima, p: float, method: str = "gumbel") -> tuple[float, dict]:
    """The threshold ``tau`` exceeded by a window maximum with probability ``p``.

    Parameters
    ----------
    maxima : (n,) window maxima of the persistent level (finite, n >= 2).
    p : per-window probability (:func:`per_window_probability`), ``0 < p < 1``.
    method : ``"gumbel"`` (module docstring) or ``"empirical"`` (the ``1 - p`` sample
        quantile; refused when ``n p < 1``: the sample cannot hold that quantile).

    Returns
    -------
    tau : float, >= 0
    info : dict
        ``n``, ``max``, ``loc``/``scale`` (Gumbel), ``exceed_observed`` (maxima above
        ``tau``) and ``exceed_expected`` (``n p``).
    """
    m = np.asarray(maxima, dtype=float)
    if m.ndim != 1 or m.size < 2:
        raise ValueError(f"fit_threshold: needs at least 2 window maxima, got {m.size}")
    if not np.all(np.isfinite(m)):
        raise ValueError("fit_threshold: the window maxima must be finite")
    if not 0.0 < p < 1.0:
        raise ValueError(f"fit_threshold: p must lie in (0, 1), got {p}")
    info: dict = {"n": int(m.size), "max": float(m.max())}
    if method == "gumbel":
        mu, beta = _gumbel_fit(m)
        tau = mu - beta * math.log(-math.log1p(-p))
        info |= {"loc": mu, "scale": beta}
    elif method == "empirical":
        if m.size * p < 1.0:
            raise ValueError(f"fit_threshold: {m.size} windows cannot give the empirical "
                             f"1 - {p:.3g} quantile (needs at least {math.ceil(1 / p)})")
        tau = float(np.quantile(m, 1.0 - p, method="higher"))
    else:
        raise ValueError(f"fit_threshold: unknown method {method!r} (one of {METHODS})")
    tau = max(float(tau), 0.0)
    info |= {"exceed_observed": int(np.count_nonzero(m > tau)),
             "exceed_expected": float(m.size * p)}
    return tau, info
