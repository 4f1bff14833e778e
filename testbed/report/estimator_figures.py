"""The report's figures of every estimator overlaid on one fault (the T-S observer, baselines).

Each estimator has the colour it has in the Rerun views
(:func:`testbed.recording.styles.estimator_styles`) and a line style of its own.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from testbed.recording.styles import estimator_styles
from testbed.report import canvas
from testbed.report.claims import CLAIMED_SETTLE_S
from testbed.report.runs import ReportRun
from testbed.report.text import fault_kind, missing, slug, unit_text
from testbed.run.summary import FaultEvent

__all__ = ["estimator_figures"]

#: Line style per estimator (the colours are the recording's, one definition).
_ESTIMATOR_STYLES = {"ts": "-", "ekf": "--", "kalman": ":"}




def _fault_estimates(run: ReportRun, j: int) -> dict[str, np.ndarray]:
    """Column ``j`` of every estimator's fault estimate: the T-S observer's, the baselines'."""
    rec = run.record
    out = {"ts": rec.f_est[:, j]}
    for name, (_z, f_est) in rec.baselines.items():
        out[name] = np.asarray(f_est)[:, j]
    return out


def _event_settles(run: ReportRun, event: FaultEvent) -> list[float]:
    """Settle times of ``event`` for every estimator that settled after it."""
    times = [] if missing(event.settle_time_s) else [event.settle_time_s]
    for e in (run.summary.estimators or {}).values():
        times += [ev.settle_time_s for ev in e.events
                  if (ev.name, ev.event, ev.onset_s) == (event.name, event.event, event.time_s)
                  and not missing(ev.settle_time_s)]
    return times


def _colours(run: ReportRun) -> dict[str, tuple[float, float, float]]:
    """Each estimator's colour in the run's Rerun views, as matplotlib's RGB in [0, 1]."""
    return {name: tuple(c / 255 for c in rgb)  # type: ignore[misc]
            for name, (_label, rgb) in estimator_styles(run.record).items()}


def _overlay(ax, run: ReportRun, true: np.ndarray, estimates: dict[str, np.ndarray],
             sel: np.ndarray | slice, *, labels: bool) -> None:
    t = np.asarray(run.record.t, dtype=float)
    colours = _colours(run)
    ax.plot(t[sel], true[sel], color="black", lw=1.8, label="injected fault" if labels else None)
    for name, est in estimates.items():
        ax.plot(t[sel], est[sel], color=colours[name],
                ls=_ESTIMATOR_STYLES.get(name, "-."), lw=1.2,
                label=f"{name} estimate" if labels else None)
    ax.grid(alpha=0.3)


def _zoom_panel(ax, run: ReportRun, j: int, event: FaultEvent, title: str, *,
                clip: bool) -> None:
    """Fault ``j`` (its truth, every estimate, its band) around one fault change.

    With ``clip`` the y axis shows the step's scale (one step either side of the truth),
    so settling into the band stays visible under a transient many steps high; the
    clipped peak is written on the panel.
    """
    rec = run.record
    t = np.asarray(rec.t, dtype=float)
    settles = _event_settles(run, event)
    span = max([0.6, 2.0 * CLAIMED_SETTLE_S] + [1.5 * s for s in settles])
    sel = (t >= event.time_s - 0.2 * span) & (t <= event.time_s + span)
    true = rec.f_true[:, j]
    own = [f for f in run.summary.faults if f.name == rec.fault_names[j]]
    band = own[0].band if own and not missing(own[0].band) else 0.0
    if band > 0:
        unit = unit_text(rec.fault_units, j)
        ax.fill_between(t[sel], true[sel] - band, true[sel] + band, color="tab:green",
                        alpha=0.15, lw=0, label=f"settling band ±{band:.3g} {unit}".rstrip())
    estimates = _fault_estimates(run, j)
    _overlay(ax, run, true, estimates, sel, labels=False)
    ax.axvline(event.time_s, color="gray", lw=1.0, ls=":")
    if clip and not missing(event.magnitude) and event.magnitude != 0:
        step = abs(event.magnitude)
        lo, hi = float(np.min(true[sel])) - step, float(np.max(true[sel])) + step
        peak = {k: (float(np.min(v[sel])), float(np.max(v[sel]))) for k, v in estimates.items()}
        out = [k for k, (vmin, vmax) in peak.items() if vmin < lo or vmax > hi]
        if out:
            ax.set_ylim(lo, hi)
            ax.text(0.99, 0.04, "clipped: " + ", ".join(
                f"{k} spans [{peak[k][0]:.3g}, {peak[k][1]:.3g}]" for k in out),
                transform=ax.transAxes, fontsize=7.5, ha="right", va="bottom", color="0.3")
    ax.set(title=title, xlabel="time [s]", xlim=(t[sel][0], t[sel][-1]))
    ax.title.set_fontsize(9)


def _zoom_events(run: ReportRun, name: str) -> tuple[FaultEvent | None, FaultEvent | None]:
    """The first change of fault ``name`` and the first change of another fault."""
    own = [f for f in run.summary.faults if f.name == name]
    other = [f for f in run.summary.faults if f.name != name]
    return (min(own, key=lambda f: f.time_s) if own else None,
            min(other, key=lambda f: f.time_s) if other else None)


def _estimator_figure(path: Path, run: ReportRun, j: int) -> str:
    """Fault ``j`` of one run: every estimator over the run, and two zooms; the caption."""
    rec, name = run.record, run.record.fault_names[j]
    unit = unit_text(rec.fault_units, j)
    own, other = _zoom_events(run, name)
    fig = canvas.blank_figure((11.0, 7.0))
    grid = fig.add_gridspec(2, 2, left=0.085, right=0.985, top=0.9, bottom=0.13, hspace=0.42,
                            wspace=0.16)
    top = fig.add_subplot(grid[0, :])
    t, true = np.asarray(rec.t, dtype=float), rec.f_true[:, j]
    estimates = _fault_estimates(run, j)
    canvas.shade(top, rec.windows, rec.fault_names, only=name)
    _overlay(top, run, true, estimates, slice(None), labels=True)
    _clip_overlay(top, true, estimates, unit)
    kind = fault_kind(rec.fault_channel(name))
    top.set(title=f"{kind.capitalize()} {name}: every estimator over the run",
            xlabel="time [s]", ylabel=f"{name} [{unit}]" if unit else name, xlim=(t[0], t[-1]))
    zooms = [(own, f"settling after {name} {own.event} at t = {own.time_s:.4g} s")
             if own else None,
             (other, f"cross-coupling: {name} after {other.name} {other.event} at "
                     f"t = {other.time_s:.4g} s") if other else None]
    for col, zoom in enumerate(zooms):
        ax = fig.add_subplot(grid[1, col])
        if zoom is None:
            ax.set_axis_off()
            continue
        _zoom_panel(ax, run, j, *zoom, clip=col == 0)
        if col == 0:
            ax.set_ylabel(f"{name} [{unit}]" if unit else name)
    fig.suptitle(f"{run.tag}: {name} estimated by {', '.join(estimates)}", fontsize=11,
                 y=0.975)
    canvas.figure_legend(fig, fig.axes, ncols=len(estimates) + 2, fixed=True)
    canvas.save(fig, path)
    return (f"Estimators compared on {kind} {name}: the whole run, the settling after its "
            "first change and the cross-coupling after the other fault's first change")


def _clip_overlay(ax, true: np.ndarray, estimates: dict[str, np.ndarray], unit: str) -> None:
    """Clip the whole-run panel to the fault's scale when transient peaks dwarf it."""
    scale = float(np.nanmax(np.abs(true))) or 1.0
    peaks = {k: float(np.nanmax(np.abs(v))) for k, v in estimates.items() if np.isfinite(v).any()}
    if peaks and max(peaks.values()) > 2.0 * scale:
        ax.set_ylim(-1.0 * scale, 2.0 * scale)
        worst = max(peaks, key=peaks.get)
        ax.text(0.01, 0.96, f"axis clipped: {worst}'s transient peaks reach "
                f"{peaks[worst]:.3g} {unit} (see the zooms)", transform=ax.transAxes,
                fontsize=8, va="top", color="0.3")


def estimator_figures(run: ReportRun, out_dir: Path) -> list[tuple[str, str]]:
    """One overlay figure per fault when the record holds baseline estimates (else none)."""
    if not run.record.baselines:
        return []
    figures = []
    for j, name in enumerate(run.record.fault_names):
        file = f"{run.label}_estimators_{slug(name)}.png"
        figures.append((_estimator_figure(out_dir / file, run, j), file))
    return figures


# ------------------------------------------------------------ region against decay
