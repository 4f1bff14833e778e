"""The report's detection figure: every estimator's alarms over the run, and the delays.

Top: one row per estimator and fault channel, a bar wherever the alarm is on, the fault
windows shaded. Bottom: the detection delay of every fault episode per estimator (a
cross where the episode was missed). Drawn only for a run with ``[detection]``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from testbed.recording.styles import estimator_styles
from testbed.report import canvas
from testbed.report.runs import ReportRun

__all__ = ["detection_figures"]


def _intervals(t: np.ndarray, on: np.ndarray) -> list[tuple[float, float]]:
    """``(start, width)`` of each run of ``on`` (a sample lasts until the next)."""
    dt = float(t[1] - t[0]) if t.size > 1 else 1.0
    edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
    return [(float(t[a]), (b - a) * dt) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _timeline(ax, run: ReportRun, colours) -> None:
    rec = run.record
    rows = [(name, j) for name in rec.alarms for j in range(len(rec.fault_names))]
    canvas.shade(ax, rec.windows, rec.fault_names)
    for y, (name, j) in enumerate(rows):
        bars = _intervals(rec.t, np.asarray(rec.alarms[name])[:, j])
        ax.broken_barh(bars, (y - 0.35, 0.7), color=colours[name])
    ax.set_yticks(range(len(rows)), [f"{n} {rec.fault_names[j]}" for n, j in rows])
    ax.set_ylim(len(rows) - 0.5, -0.5)
    ax.set_xlim(float(rec.t[0]), float(rec.t[-1]))
    ax.set_xlabel("t [s]")
    ax.set_title("Alarms (bars) over the fault windows (shaded)")


def _delays(ax, run: ReportRun, colours) -> None:
    estimators = {n: e.detection for n, e in (run.summary.estimators or {}).items()
                  if e.detection is not None}
    events = next(iter(estimators.values())).events
    width = 0.8 / max(len(estimators), 1)
    for i, (name, d) in enumerate(estimators.items()):
        x = np.arange(len(events)) + (i - (len(estimators) - 1) / 2) * width
        delays = [np.nan if e.delay_s is None else 1e3 * e.delay_s for e in d.events]
        ax.bar(x, delays, width=width * 0.9, color=colours[name], label=name)
        for xi, e in zip(x, d.events, strict=True):
            if e.delay_s is None:
                ax.plot(xi, 0, "x", color=colours[name], ms=8)
    ax.set_xticks(range(len(events)), [f"{e.name} {e.kind}\n{e.onset_s:g} s" for e in events],
                  fontsize=7)
    ax.set_ylabel("detection delay [ms]")
    ax.set_title("Delay per fault episode (x: missed)")
    ax.legend(fontsize=7, loc="upper right")


def detection_figures(run: ReportRun, out_dir: Path) -> list[tuple[str, str]]:
    """``<label>_detection.png`` for a run with alarms (else none): caption and file."""
    rec = run.record
    if not rec.alarms or run.summary.detection is None:
        return []
    colours = {name: tuple(c / 255 for c in rgb)
               for name, (_label, rgb) in estimator_styles(rec).items()}
    n_rows = len(rec.alarms) * len(rec.fault_names)
    has_events = any(e.detection is not None and e.detection.events
                     for e in (run.summary.estimators or {}).values())
    fig, axes = canvas.new_figure((9.0, 1.2 + 0.32 * n_rows + (2.6 if has_events else 0)),
                                  2 if has_events else 1, 1,
                                  gridspec_kw={"height_ratios": [n_rows, 8]}
                                  if has_events else None)
    _timeline(axes[0, 0], run, colours)
    if has_events:
        _delays(axes[1, 0], run, colours)
    file = f"{run.label}_detection.png"
    canvas.save(fig, out_dir / file)
    return [("Detection: every estimator's alarms and its delay per fault episode", file)]
