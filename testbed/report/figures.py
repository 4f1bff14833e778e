"""The report's matplotlib figures: the paper's Figs. 1-8 analogues, zooms, ``main.png``.

Each function draws one figure into a file on the Agg canvas (:mod:`testbed.report.canvas`);
the estimators overlaid per fault are :mod:`testbed.report.estimator_figures`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from testbed.plant.signals import FaultWindow
from testbed.report import canvas
from testbed.report.claims import CLAIMED_SETTLE_S
from testbed.report.runs import ReportRun
from testbed.report.text import fault_kind, fmt, missing, pretty, slug, unit_text, verdict
from testbed.run.summary import FaultEvent

__all__ = ["main_figure", "region_decay_figure", "run_figures"]


def _signal_figure(
    path: Path,
    t: np.ndarray,
    true: np.ndarray,
    est: np.ndarray,
    *,
    title: str,
    ylabel: str,
    true_label: str,
    windows: list[FaultWindow],
    fault_names: tuple[str, ...],
    only: str | None = None,
) -> None:
    fig, axes = canvas.new_figure(
        (9.0, 3.6), margins={"left": 0.085, "right": 0.985, "top": 0.9, "bottom": 0.26}
    )
    ax = axes[0, 0]
    canvas.shade(ax, windows, fault_names, only)
    ax.plot(t, true, color="black", lw=1.6, label=true_label)
    ax.plot(t, est, color="tab:blue", lw=1.1, ls="--", label="observer estimate")
    ax.set(xlabel="time [s]", ylabel=ylabel, xlim=(t[0], t[-1]))
    ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=11, y=0.985)
    canvas.figure_legend(fig, axes, fixed=True)
    canvas.save(fig, path)


def _zoom_span(event: FaultEvent) -> float:
    """Seconds shown after the event: twice the bound (or the claim), 1.5 x the settling."""
    bound, settle = event.settle_bound_s, event.settle_time_s
    span = max(0.6, 2.0 * (bound if not missing(bound) else CLAIMED_SETTLE_S))
    if not missing(settle):
        span = max(span, 1.5 * settle)
    return span


def _zoom_markers(axes, event: FaultEvent) -> None:
    """The event, the bound and the settling instant as vertical lines on both axes."""
    onset, bound, settle = event.time_s, event.settle_bound_s, event.settle_time_s
    for ax in axes:
        ax.axvline(onset, color="gray", lw=1.0, ls=":", label=event.event)
        if not missing(bound):
            ax.axvline(
                onset + bound, color="tab:red", lw=1.0, ls="-.", label=f"bound {bound:.3g} s"
            )
        if not missing(settle):
            ax.axvline(
                onset + settle, color="tab:green", lw=1.4, label=f"settled after {settle:.3g} s"
            )
        ax.grid(alpha=0.3)


def _zoom_figure(path: Path, run: ReportRun, event: FaultEvent) -> bool:
    """Settling after one fault event (an onset or an end) in the band the metrics used.

    The band is the event's own (``FaultEvent.band``: ``max(band_rel |step|, band_abs)``
    from the scenario's bounds, :mod:`testbed.run.metrics`); none is drawn when it is 0.
    Returns False if the event cannot be drawn.
    """
    rec, name, onset = run.record, event.name, event.time_s
    if name not in rec.fault_names or missing(onset):
        return False
    j = rec.fault_names.index(name)
    t = np.asarray(rec.t, dtype=float)
    span = _zoom_span(event)
    sel = (t >= onset - 0.2 * span) & (t <= onset + span)
    if sel.sum() < 2:
        return False
    ts, ft, fe = t[sel], rec.f_true[sel, j], rec.f_est[sel, j]
    band = event.band if not missing(event.band) else 0.0
    unit = unit_text(rec.fault_units, j)
    band_label = f"settling band ±{band:.3g} {unit}".rstrip()

    fig, axes = canvas.new_figure(
        (8.0, 5.4),
        2,
        1,
        sharex=True,
        height_ratios=[2, 1],
        margins={"left": 0.1, "right": 0.98, "top": 0.93, "bottom": 0.2, "hspace": 0.08},
    )
    top, bottom = axes[0, 0], axes[1, 0]
    canvas.shade(top, rec.windows, rec.fault_names, only=name)
    if band > 0:
        top.fill_between(ts, ft - band, ft + band, color="tab:green", alpha=0.18, label=band_label)
        bottom.axhspan(-band, band, color="tab:green", alpha=0.18, label=band_label)
    top.plot(ts, ft, color="black", lw=1.6, label=f"injected {name}")
    top.plot(ts, fe, color="tab:blue", lw=1.2, ls="--", label="estimate")
    bottom.plot(ts, fe - ft, color="tab:blue", lw=1.2, label="estimate - injected")
    _zoom_markers((top, bottom), event)
    settle = event.settle_time_s
    settled = f"settled in {settle:.3g} s" if not missing(settle) else "never settled"
    fig.suptitle(
        f"{run.label}: {name} {event.event} at t = {onset:.4g} s, {settled} "
        f"(bound {fmt(event.settle_bound_s, unit='s')}, {verdict(event.passed)})",
        fontsize=11,
        y=0.985,
    )
    top.set(ylabel=f"{name} [{unit}]" if unit else name)
    bottom.set(
        xlabel="time [s]", ylabel=f"error [{unit}]" if unit else "error", xlim=(ts[0], ts[-1])
    )
    canvas.figure_legend(fig, axes, ncols=4, fixed=True)
    canvas.save(fig, path)
    return True


@dataclass(frozen=True)
class _Series:
    """One true signal and its estimate, for one of the Figs. 1-8 analogues."""

    name: str
    caption: str
    true: np.ndarray
    estimate: np.ndarray
    ylabel: str
    true_label: str
    only: str | None  # shade only this fault's windows (None: all)


def _paper_series(run: ReportRun) -> list[_Series]:
    """Figs. 1-2 (faults, actuator then sensor) and 3-8 (states), in the paper's order."""
    rec, series = run.record, []
    for j, name in enumerate(rec.fault_names):
        unit = unit_text(rec.fault_units, j)
        series.append(_Series(
            name, f"Fig. {j + 1} analogue: {fault_kind(rec.fault_channel(name))} {name} and "
            "its estimate", rec.f_true[:, j], rec.f_est[:, j],
            f"{name} [{unit}]" if unit else name, f"injected {name}", name))
    for i, name in enumerate(rec.state_names):
        unit, number = unit_text(rec.state_units, i), len(series) + 1
        series.append(_Series(
            name, f"Fig. {number} analogue: {pretty(name)} and its estimate", rec.z_true[:, i],
            rec.z_est[:, i], f"{pretty(name)} [{unit}]" if unit else pretty(name),
            f"{pretty(name)} (MuJoCo)", None))
    return series


def _paper_figures(run: ReportRun, out_dir: Path) -> list[tuple[str, str]]:
    """Draw the Figs. 1-8 analogues of one run."""
    rec, figures = run.record, []
    t = np.asarray(rec.t, dtype=float)
    for number, s in enumerate(_paper_series(run), start=1):
        file = f"{run.label}_fig{number}_{slug(s.name)}.png"
        _signal_figure(out_dir / file, t, s.true, s.estimate, title=f"{s.caption} ({run.tag})",
                       ylabel=s.ylabel, true_label=s.true_label, windows=rec.windows,
                       fault_names=rec.fault_names, only=s.only)
        figures.append((s.caption, file))
    return figures


def _zoom_figures(run: ReportRun, out_dir: Path) -> list[tuple[str, str]]:
    """One zoom per fault event of the summary (onset or end) that falls inside the record."""
    figures = []
    for k, event in enumerate(run.summary.faults):
        file = f"{run.label}_zoom{k + 1:02d}_{slug(event.name)}.png"
        if _zoom_figure(out_dir / file, run, event):
            unit = unit_text(run.record.fault_units, run.record.fault_names.index(event.name))
            caption = (f"Zoom {k + 1}: {event.name} {event.event} at {fmt(event.time_s)} s "
                       f"against its settling band (±{fmt(event.band, unit=unit)})")
            figures.append((caption, file))
    return figures


def run_figures(run: ReportRun, out_dir: Path) -> list[tuple[str, str]]:
    """Draw every figure of one run into ``out_dir``; ``(caption, file name)`` of each."""
    return _paper_figures(run, out_dir) + _zoom_figures(run, out_dir)


def _clip_to_fault_scale(top, bottom, f_true: np.ndarray, estimates: list[np.ndarray],
                         unit: str) -> None:
    """Clip the axes to the fault's scale when transient peaks dwarf it, and say so.

    (Peaks right after an onset can be 20 x the step; the settled behaviour is what
    the figure is for.)
    """
    scale = float(np.nanmax(np.abs(f_true))) or 1.0
    peak = max(float(np.nanmax(np.abs(e))) for e in estimates) if estimates else 0.0
    if np.isfinite(peak) and peak > 2.0 * scale:
        top.set_ylim(-1.0 * scale, 2.0 * scale)
        bottom.set_ylim(-0.5 * scale, 0.5 * scale)
        top.text(0.01, 0.97, f"axes clipped: transient peaks reach {peak:.3g} {unit}",
                 transform=top.transAxes, fontsize=8, va="top", color="0.3")


def _main_column(top, bottom, runs: list[ReportRun], j: int, name: str) -> None:
    """One fault of ``main.png``: injected and estimates on top, errors below."""
    first = runs[0].record
    unit = unit_text(first.fault_units, j) if first.fault_names else ""
    kind = fault_kind(first.fault_channel(name))
    for ax in (top, bottom):
        canvas.shade(ax, first.windows, first.fault_names, only=name)
        ax.grid(alpha=0.3)
    if first.fault_names:
        top.plot(first.t, first.f_true[:, j], color="black", lw=1.8, label="injected fault")
    estimates = []
    for r, run in enumerate(runs):
        rec = run.record
        if name not in rec.fault_names:
            continue
        jj = rec.fault_names.index(name)
        colour = canvas.RUN_COLOURS[r % len(canvas.RUN_COLOURS)]
        top.plot(rec.t, rec.f_est[:, jj], color=colour, lw=1.1, ls="--",
                 label=f"estimate, {run.tag}")
        bottom.plot(rec.t, rec.f_est[:, jj] - rec.f_true[:, jj], color=colour, lw=1.0)
        estimates.append(rec.f_est[:, jj])
    if first.fault_names:
        _clip_to_fault_scale(top, bottom, first.f_true[:, j], estimates, unit)
    top.set(title=f"{kind.capitalize()} {name}: injected vs estimated",
            ylabel=f"{name} [{unit}]" if unit else name)
    bottom.set(
        title=f"{kind.capitalize()} estimation error (estimate - injected)",
        xlabel="time [s]",
        ylabel=f"error [{unit}]" if unit else "error",
    )


def main_figure(runs: list[ReportRun], path: Path) -> None:
    """``main.png``: faults (injected vs each run's estimate) over their estimation errors."""
    names = runs[0].record.fault_names or ("(no fault)",)
    fig, axes = canvas.new_figure((11.0, 6.4), 2, len(names), sharex="col")
    for j, name in enumerate(names):
        _main_column(axes[0, j], axes[1, j], runs, j, name)
    fig.suptitle(
        "T-S descriptor observer on the MuJoCo flexible-joint robot: fault estimation", fontsize=12
    )
    canvas.figure_legend(fig, axes, ncols=3)
    canvas.save(fig, path)




def region_decay_figure(curves: dict[str, tuple[list[float], list[float | None]]],
                        path: Path, *, beta: float | None = None,
                        title: str = "Certified decay against the region") -> None:
    """The best certified decay of each design's gains against the region (issue 9).

    Parameters
    ----------
    curves : dict
        ``design name -> (regions_deg, decays)``; a decay of None (nothing certified on
        that region) is left out of the curve and marked at the top of the axes.
    path : Path
        The PNG written.
    beta : float, optional
        A decay drawn as a reference line (the designs' target).
    title : str
    """
    fig, axes = canvas.new_figure((8.0, 4.8), margins={"left": 0.1, "right": 0.98, "top": 0.92,
                                                 "bottom": 0.21})
    ax = axes[0, 0]
    for k, (name, (regions, decays)) in enumerate(curves.items()):
        colour = canvas.RUN_COLOURS[k % len(canvas.RUN_COLOURS)]
        r = np.asarray(regions, dtype=float)
        d = np.array([np.nan if v is None else v for v in decays], dtype=float)
        ax.plot(r, d, color=colour, marker="o", ms=3, lw=1.4, label=name)
        lost = r[np.isnan(d)]
        if lost.size:
            ax.plot([lost.min()], [1.0], color=colour, marker="x", ms=8, mew=2, ls="none")
    ax.axhline(1.0, color="black", lw=1.0, label="decay 1 (no convergence proven)")
    if beta is not None:
        ax.axhline(beta, color="gray", lw=1.0, ls="--", label=f"target decay {beta:g}")
    ax.set(xlabel="region |θl|, |θ̂l| ≤ … [deg]", ylabel="best certified decay per sample",
           title=title)
    ax.text(0.01, 0.03, "x: the first region of the grid where nothing is certified "
            "(markers of equal regions overlap)", transform=ax.transAxes, fontsize=8,
            color="0.3")
    ax.grid(alpha=0.3)
    canvas.figure_legend(fig, axes, ncols=3, fixed=True)
    canvas.save(fig, path)
