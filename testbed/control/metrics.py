"""Control metrics of closed loops and the ``[bounds]`` that judge them.

The definitions are in :mod:`testbed.control.summary` (and docs/control.md):
:func:`run_metrics` gives one loop's :class:`ControlRun`, :func:`control_summary` the
accommodated run beside the compared ones, the ratios per fault window and the bounds.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import fields

import numpy as np

from testbed.control.summary import ControlBound, ControlRun, ControlSummary, ControlWindow
from testbed.plant.signals import FaultWindow
from testbed.scenario import BoundsConfig
from testbed.scenario.control import ControlConfig

__all__ = [
    "control_summary",
    "run_metrics",
    "window_mask",
]


def window_mask(t: np.ndarray, window: FaultWindow) -> np.ndarray:
    """The samples of ``[onset_s, end_s)``, as the fault schedule selects them."""
    return (t >= window.onset_s - 1e-12) & (t < window.end_s - 1e-12)


def _figures(t: np.ndarray, error: np.ndarray, effort: np.ndarray) -> dict[str, float]:
    """RMSE and max of ``error``, max of ``|effort|`` and its first time, over all rows."""
    j = int(np.argmax(np.abs(effort)))
    return {"tracking_rmse_rad": float(np.sqrt(np.mean(error**2))),
            "tracking_max_abs_rad": float(np.max(np.abs(error))),
            "effort_max_abs_v": float(abs(effort[j])), "effort_max_time_s": float(t[j])}


def run_metrics(accommodate: str, t: np.ndarray, link_angle: np.ndarray,
                reference: np.ndarray, u: np.ndarray, windows: Sequence[FaultWindow],
                *, interleaved: bool) -> ControlRun:
    """Tracking ``e = thl - r`` and effort ``u`` over the run and each fault window.

    Parameters
    ----------
    accommodate : str
        What fed back in this loop.
    t, link_angle, reference, u : (N,) arrays
        Sample times, the plant's true link angle, ``r`` and the voltage sent.
    windows : sequence of FaultWindow
        The scenario's fault episodes; a window without samples is left out.
    interleaved : bool
    """
    error = np.asarray(link_angle, float) - np.asarray(reference, float)
    u = np.asarray(u, float).reshape(-1)
    per_window = []
    for w in windows:
        mask = window_mask(t, w)
        if mask.any():
            per_window.append(ControlWindow(
                name=w.name, kind=w.kind, start_s=w.onset_s, end_s=w.end_s,
                **_figures(t[mask], error[mask], u[mask])))
    return ControlRun(accommodate=accommodate, interleaved=interleaved, windows=per_window,
                      **_figures(t, error, u))


def _ratio(a: float, b: float) -> float | None:
    """``a / b``, None when ``b`` is 0 (no ratio to a perfect loop)."""
    return None if b == 0.0 else a / b


def _with_ratios(main: ControlRun, compared: Mapping[str, ControlRun]) -> list[ControlWindow]:
    """The accommodated run's windows, each with its RMSE ratio to every compared run."""
    out = []
    for i, w in enumerate(main.windows):
        ratios = {name: _ratio(w.tracking_rmse_rad, run.windows[i].tracking_rmse_rad)
                  for name, run in compared.items()}
        out.append(ControlWindow(**{**w.__dict__, "rmse_ratio": ratios or None}))
    return out


def _bounds(main: ControlRun, windows: list[ControlWindow], bounds: BoundsConfig
            ) -> list[ControlBound]:
    """Every control bound the scenario sets, checked on the accommodated run."""
    checks: list[tuple[str, float | None, float | None]] = [
        ("tracking_rmse_rad", main.tracking_rmse_rad, bounds.tracking_rmse_rad),
        ("tracking_max_abs_rad", main.tracking_max_abs_rad, bounds.tracking_max_abs_rad),
        ("effort_max_abs_v", main.effort_max_abs_v, bounds.effort_max_abs_v),
        ("window_tracking_rmse_rad", max((w.tracking_rmse_rad for w in windows), default=None),
         bounds.window_tracking_rmse_rad),
    ]
    for name, limit in bounds.tracking_rmse_ratio.items():
        ratios = [w.rmse_ratio[name] for w in windows]
        # a window where the compared run tracks perfectly (ratio None) cannot be met
        worst = None if any(r is None for r in ratios) else max(ratios, default=None)
        checks.append((f"tracking_rmse_ratio.{name}", worst, limit))
    return [ControlBound(name=n, value=v, bound=b, passed=v is not None and v <= b)
            for n, v, b in checks if b is not None]


def control_summary(cfg: ControlConfig, sensor_fault_output: str | None,
                    runs: Mapping[str, ControlRun], bounds: BoundsConfig) -> ControlSummary:
    """The summary's ``control`` section from every loop's metrics.

    Parameters
    ----------
    cfg : ControlConfig
    sensor_fault_output : str or None
        The scenario's sensor-fault channel (the default correction).
    runs : mapping
        ``accommodate value -> ControlRun`` for ``cfg.runs`` (the accommodated run first).
    bounds : BoundsConfig
    """
    main = runs[cfg.accommodate]
    compared = {name: runs[name] for name in cfg.compare}
    windows = _with_ratios(main, compared)
    checks = _bounds(main, windows, bounds)
    return ControlSummary(
        **{f.name: getattr(main, f.name) for f in fields(ControlRun)} | {"windows": windows},
        actuator=cfg.actuator,
        correct=list(cfg.corrected(sensor_fault_output)), compare=compared, bounds=checks,
        passed=all(b.passed for b in checks))
