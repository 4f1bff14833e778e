"""The closed loops of a ``[control]`` run in the report: a table and a figure per window.

:func:`control_lines` tabulates every loop's tracking and effort (the summary's
``control`` section) over the run and per fault window, with the accommodated loop's
RMSE ratio to each compared loop and the control bounds; :func:`control_figures` draws,
per fault window, the tracking error and the voltage sent to the motor of every loop
(with accommodation and without), from the record's ``control`` signals.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from testbed.control.summary import ControlRun, ControlSummary, ControlWindow
from testbed.report.text import fmt, table

if TYPE_CHECKING:  # the figures' side: control_lines (the recording's) needs neither
    from testbed.report.runs import ReportRun

__all__ = ["control_figures", "control_lines"]

#: Seconds shown before a window's onset and after its end.
_BEFORE_S, _AFTER_S = 1.0, 3.0


def _runs(control: ControlSummary) -> dict[str, ControlRun | ControlSummary]:
    return {control.accommodate: control, **control.compare}


def _window_rows(control: ControlSummary) -> list[list[str]]:
    rows = []
    for name, run in _runs(control).items():
        for w in run.windows:
            ratio = "" if w.rmse_ratio is None else ", ".join(
                f"{k}: {fmt(v, '.3g')}" for k, v in w.rmse_ratio.items())
            rows.append([f"`{name}`", f"{w.name} [{w.start_s:g}, {w.end_s:g}) s",
                         fmt(w.tracking_rmse_rad, ".3g"), fmt(w.tracking_max_abs_rad, ".3g"),
                         f"{fmt(w.effort_max_abs_v, '.3g')} at {w.effort_max_time_s:.2f} s",
                         ratio])
    return rows


def control_lines(summary) -> list[str]:
    """The ``### Fault-tolerant control`` section (nothing without ``[control]``)."""
    control: ControlSummary | None = summary.control
    if control is None:
        return []
    fixed = ", ".join(control.correct) or "none"
    lines = ["### Fault-tolerant control", "",
             f"Accommodated with `{control.accommodate}` (actuator: "
             f"{'u_cmd - fa_hat' if control.actuator else 'off'}; corrected readings: "
             f"{fixed}; {'interleaved' if control.interleaved else 'no'} estimator in the "
             "loop). Tracking error thl - r of the plant's true link angle (docs/control.md).",
             ""]
    rows = [[f"`{name}`", fmt(run.tracking_rmse_rad, ".3g"), fmt(run.tracking_max_abs_rad, ".3g"),
             f"{fmt(run.effort_max_abs_v, '.3g')} at {run.effort_max_time_s:.2f} s"]
            for name, run in _runs(control).items()]
    lines += table(["loop", "RMSE [rad]", "max [rad]", "max |u| [V]"], rows)
    if control.windows:
        lines += table(["loop", "window", "RMSE [rad]", "max [rad]", "max |u| [V]",
                        "RMSE ratio (accommodated / compared)"], _window_rows(control))
    if control.bounds:
        lines += table(["bound", "value", "limit", "result"],
                       [[f"`{b.name}`", fmt(b.value, ".4g"), fmt(b.bound, ".4g"),
                         "pass" if b.passed else "FAIL"] for b in control.bounds])
    return lines


def _window_figure(path: Path, run: ReportRun, w: ControlWindow) -> None:
    """Tracking error and applied voltage of every loop around one fault window."""
    from testbed.report import canvas  # figures: testbed report only

    t = run.record.t
    mask = (t >= w.start_s - _BEFORE_S) & (t <= w.end_s + _AFTER_S)
    fig, axes = canvas.new_figure((9.0, 5.4), 2, 1, sharex=True,
                                  margins={"left": 0.1, "right": 0.985, "top": 0.92,
                                           "bottom": 0.17, "hspace": 0.12})
    top, bottom = axes[0, 0], axes[1, 0]
    for i, (name, s) in enumerate(run.record.control.items()):
        colour = canvas.RUN_COLOURS[i % len(canvas.RUN_COLOURS)]
        label = name if i else f"{name} (accommodated)"
        top.plot(t[mask], (s["link_true"] - s["reference"])[mask], color=colour, lw=1.2,
                 label=label)
        bottom.plot(t[mask], s["u"][mask], color=colour, lw=1.2)
    for ax in (top, bottom):
        ax.axvspan(w.start_s, w.end_s, color=canvas.FAULT_COLOURS[0], alpha=0.08, lw=0)
        ax.grid(alpha=0.3)
    top.set_ylabel("thl - r [rad]")
    bottom.set_ylabel("u sent [V]")
    bottom.set_xlabel("t [s]")
    top.set_title(f"{w.name} ({w.kind}) window [{w.start_s:g}, {w.end_s:g}) s: tracking "
                  "with and without accommodation")
    canvas.figure_legend(fig, [top], ncols=4, fixed=True)
    canvas.save(fig, path)


def control_figures(run: ReportRun, out_dir: Path) -> list[tuple[str, str]]:
    """One figure per fault window of the accommodated loop (nothing without control)."""
    control = run.summary.control
    if control is None or not run.record.control:
        return []
    out = []
    for j, w in enumerate(control.windows):
        name = f"{run.label}_control{j + 1:02d}.png"
        _window_figure(out_dir / name, run, w)
        out.append((f"{run.label}: {w.name} window [{w.start_s:g}, {w.end_s:g}) s, tracking "
                    "error and voltage with and without accommodation", name))
    return out

