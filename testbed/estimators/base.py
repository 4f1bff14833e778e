"""What every estimator of a run produces, besides the T-S observer's own record.

:class:`EstimatorTrace`: one estimator's signals over a run, and
:func:`time_estimator`, the wall-clock cost of running one over a record.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

__all__ = [
    "EstimatorTrace",
    "time_estimator",
]


@dataclass
class EstimatorTrace:
    """One estimator's signals over a run, one row per sample ``k`` (prediction k|k-1).

    Attributes
    ----------
    name : str
        ``"ekf"``, ``"kalman"`` or ``"ts"``.
    z_est : (N, 6) descriptor-state estimate ``[thm, thl, wm, wl, am, al]`` (the
        accelerations from the estimate and ``u_k``, as the observer's ``X2h_k``).
    f_est : (N, nf) fault estimates (``fa`` then ``fs``).
    y_pred : (N, p) predicted outputs.
    cost_per_sample_us : float
        Wall-clock time of the filter loop over the record divided by ``N`` (µs).
    """

    name: str
    z_est: np.ndarray
    f_est: np.ndarray
    y_pred: np.ndarray
    cost_per_sample_us: float


def time_estimator(run, n_samples: int) -> tuple[object, float]:
    """Call ``run()`` once and return its result and the wall time per sample (µs)."""
    t0 = time.perf_counter()
    out = run()
    return out, (time.perf_counter() - t0) / max(n_samples, 1) * 1e6
