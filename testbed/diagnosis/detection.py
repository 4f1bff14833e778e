"""The decision rule: from a fault estimate to alarms, the same for every estimator.

For fault channel ``c`` with estimate ``fh_k`` (the one-step prediction ``x_{k|k-1}`` of
the estimator contract) and threshold ``tau_c`` (``docs/diagnosis.md``, "Decision rule"):

statistic (zero before the arming sample ``k_arm``)
    ``"band"``: ``s_k = |fh_k|``.
    ``"cusum"``: ``s_k = max(g+_k, g-_k)`` with ``g+_k = min(c, max(0, g+_{k-1} + fh_k -
    nu_c))``, ``g-_k = min(c, max(0, g-_{k-1} - fh_k - nu_c))``, ``g+-_{k_arm - 1} = 0``
    (Page's two-sided CUSUM with reference value ``nu_c``, ``cusum_drift``, capped at
    ``c = cusum_cap * tau_c`` so that an alarm clears within ``(c - tau_c) / nu_c``
    samples once the fault is gone; uncapped, ``g`` would take as long to fall as it rose).
    The cap changes no first exceedance (``c > tau_c``), so the calibration, which looks
    at first exceedances only, uses the uncapped CUSUM, computed in closed form by
    Lindley's identity ``g_k = S_k - min(0, min_{j <= k} S_j)``, ``S`` the running sum of
    the increments.
exceedance
    ``e_k = [s_k > tau_c]``; a non-finite estimate is an exceedance (a broken estimator
    must not look healthy).
alarm (a latch with persistence ``N``)
    raised at ``k`` when ``e_{k-N+1..k}`` are all true, cleared when they are all false,
    held otherwise; off before the first raise. ``N = 1`` is ``a_k = e_k``.

:func:`persistent_level` is the largest threshold that would still raise an alarm at
``k``: ``min(s_{k-N+1..k})``; ``testbed calibrate`` takes its maximum over windows.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

__all__ = ["alarms", "exceedances", "latch", "persistent_level", "statistic"]


def _cusum_side(x: np.ndarray) -> np.ndarray:
    """``g_k = max(0, g_{k-1} + x_k)``, ``g_{-1} = 0``, by Lindley's identity."""
    s = np.cumsum(x)
    return s - np.minimum(np.minimum.accumulate(s), 0.0)


def _capped_side(x: np.ndarray, cap: float) -> np.ndarray:
    """``g_k = min(cap, max(0, g_{k-1} + x_k))``, ``g_{-1} = 0`` (the recursion itself)."""
    out = np.empty(x.size)
    g = 0.0
    for k, v in enumerate(x.tolist()):
        g = min(cap, max(0.0, g + v))
        out[k] = g
    return out


def statistic(f_est: np.ndarray, *, kind: str, k_arm: int, drift: float | None = None,
              cap: float | None = None) -> np.ndarray:
    """The detection statistic ``s_k`` of one fault channel (module docstring).

    Parameters
    ----------
    f_est : (N,) the channel's fault estimate (NaN allowed: it stays NaN in ``s``).
    kind : {"band", "cusum"}
    k_arm : int
        First sample the detector looks at; ``s_k = 0`` before it.
    drift : float, optional
        The CUSUM's reference value ``nu`` (> 0), required for ``"cusum"``.
    cap : float, optional
        The CUSUM's cap ``c`` (none: uncapped).

    Returns
    -------
    (N,) float array.
    """
    f = np.asarray(f_est, dtype=float)
    out = np.zeros(f.shape)
    tail = f[k_arm:]
    if kind == "band":
        out[k_arm:] = np.abs(tail)
    elif kind == "cusum":
        if drift is None or not drift > 0:
            raise ValueError("statistic 'cusum' needs a reference value drift > 0")
        bad = ~np.isfinite(tail)
        x = np.where(bad, 0.0, tail)
        side = _cusum_side if cap is None else (lambda v: _capped_side(v, cap))
        out[k_arm:] = np.maximum(side(x - drift), side(-x - drift))
        out[k_arm:][bad] = np.nan
    else:
        raise ValueError(f"unknown statistic {kind!r} (band or cusum)")
    return out


def exceedances(s: np.ndarray, threshold: float) -> np.ndarray:
    """``e_k = [s_k > tau]``, true where ``s_k`` is not finite."""
    s = np.asarray(s, dtype=float)
    return ~np.isfinite(s) | (s > threshold)


def latch(e: np.ndarray, persistence: int) -> np.ndarray:
    """The alarm from exceedances: raised after ``persistence`` consecutive exceedances,
    cleared after as many consecutive samples without one, held otherwise."""
    e = np.asarray(e, dtype=bool)
    n = int(persistence)
    if n < 1:
        raise ValueError(f"persistence must be >= 1, got {persistence}")
    if n == 1:
        return e.copy()
    run = np.convolve(e.astype(np.int64), np.ones(n, dtype=np.int64))[: e.size]
    event = np.where(run == n, 1, np.where(run == 0, 0, -1))
    idx = np.where(event >= 0, np.arange(e.size), -1)
    last = np.maximum.accumulate(idx)
    return np.where(last >= 0, event[np.maximum(last, 0)], 0).astype(bool)


def persistent_level(s: np.ndarray, persistence: int) -> np.ndarray:
    """``min(s_{k-N+1..k})`` (``-inf`` for ``k < N - 1``; a non-finite ``s`` counts as
    ``+inf``): an alarm is raised at ``k`` iff this exceeds the threshold."""
    s = np.where(np.isfinite(s), np.asarray(s, dtype=float), np.inf)
    n = int(persistence)
    out = np.full(s.shape, -np.inf)
    if s.size >= n:
        out[n - 1:] = np.lib.stride_tricks.sliding_window_view(s, n).min(axis=1)
    return out


def alarms(t: np.ndarray, f_est: np.ndarray, fault_names: Sequence[str],
           thresholds: Mapping[str, float], *, statistic_kind: str, persistence: int,
           arm_after_s: float, cusum_drift: Mapping[str, float] | None = None,
           cusum_cap: float = 2.0) -> np.ndarray:
    """The alarm of every fault channel, ``(N, nf)`` bool (columns in ``fault_names``).

    Parameters
    ----------
    t : (N,) sample times.
    f_est : (N, nf) one estimator's fault estimates.
    fault_names : the columns' names (``"fa"``, ``"fs"``).
    thresholds : fault name -> ``tau`` (>= 0).
    statistic_kind, persistence, arm_after_s, cusum_drift, cusum_cap :
        The rule (:class:`testbed.scenario.detection.DetectionRule`); the CUSUM is capped
        at ``cusum_cap`` times the channel's threshold.
    """
    t = np.asarray(t, dtype=float)
    f_est = np.asarray(f_est, dtype=float).reshape(t.size, -1)
    k_arm = int(np.searchsorted(t, arm_after_s - 1e-12))
    out = np.zeros(f_est.shape, dtype=bool)
    for j, name in enumerate(fault_names):
        tau = thresholds[name]
        s = statistic(f_est[:, j], kind=statistic_kind, k_arm=k_arm,
                      drift=(cusum_drift or {}).get(name),
                      cap=cusum_cap * tau if statistic_kind == "cusum" else None)
        e = exceedances(s, tau)
        e[:k_arm] = False
        out[:, j] = latch(e, persistence)
    return out
