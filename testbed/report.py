"""The reproduction report: the paper's figures re-drawn from runs, and its claims checked.

:func:`write_report` reads run directories written by the runner (``summary.json`` and
``record.npz``), draws PNG analogues of the seed paper's figures next to ``report.md``
(Fig. 1 actuator fault, Fig. 2 sensor fault, Figs. 3-8 the six states, each with its
estimate), a zoom on every fault onset against the 5 % settling band, and one overview
figure ``main.png`` for the README. ``report.md`` then sets each claim of the paper
beside what the runs measured.

Every number shown comes from ``summary.json`` (metrics, synthesis) or from the
:class:`~testbed.record.RunRecord` (curves, weight mismatch); a missing value is written
``n/a`` rather than guessed.
"""

from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from testbed.record import FaultWindow, RunRecord

__all__ = ["CLAIMED_SETTLE_S", "SETTLE_BAND", "write_report"]

CLAIMED_SETTLE_S = 0.3
"""The paper's "estimates catch up in about 0.3 s"."""

ABOUT_FACTOR = 1.5
"""A measured settle time within this factor of :data:`CLAIMED_SETTLE_S` counts as "about"."""

SETTLE_BAND = 0.05
"""Settling band, as a fraction of the fault step magnitude (5 %)."""

_DPI = 110
_FAULT_COLOURS = ("tab:red", "tab:purple", "tab:olive", "tab:cyan")
_RUN_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:brown", "tab:pink", "tab:gray")


@dataclass
class _Run:
    """One run directory, loaded."""

    directory: Path
    label: str
    summary: dict[str, Any]
    record: RunRecord
    figures: list[tuple[str, str]]  # (caption, file name)


# --------------------------------------------------------------------------- loading


def _load_run(directory: Path) -> tuple[dict[str, Any], RunRecord]:
    if not directory.is_dir():
        raise ValueError(f"run directory {directory} does not exist")
    for name in ("summary.json", "record.npz"):
        if not (directory / name).is_file():
            raise ValueError(f"run directory {directory} lacks {name}")
    summary = json.loads((directory / "summary.json").read_text())
    if not isinstance(summary, dict):
        raise ValueError(f"{directory / 'summary.json'} does not hold a JSON object")
    return summary, RunRecord.load_npz(directory / "record.npz")


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_-]+", "_", text).strip("_") or "run"


def _labels(directories: list[Path]) -> list[str]:
    """File-name prefixes: the directory names, made unique."""
    labels: list[str] = []
    for d in directories:
        base = _slug(d.resolve().name)
        label, i = base, 2
        while label in labels:
            label, i = f"{base}_{i}", i + 1
        labels.append(label)
    return labels


# --------------------------------------------------------------------------- formatting


def _missing(value: Any) -> bool:
    return value is None or (isinstance(value, float) and not math.isfinite(value))


def _fmt(value: Any, spec: str = ".3g", unit: str = "") -> str:
    """Format a number (or text) for a table; ``n/a`` when absent or not finite."""
    if _missing(value):
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float, np.integer, np.floating)):
        text = format(float(value), spec)
        return f"{text} {unit}".rstrip()
    return str(value)


def _verdict(value: Any) -> str:
    if _missing(value):
        return "n/a"
    return "PASS" if bool(value) else "FAIL"


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = ["| " + " | ".join(_cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows]
    return lines + [""]


def _get(d: Any, *keys: str) -> Any:
    """``d[k1][k2]...`` or None when any level is missing or not a dict."""
    for key in keys:
        if not isinstance(d, dict):
            return None
        d = d.get(key)
    return d


def _pretty(name: str) -> str:
    return name.replace("_", " ")


def _fault_kind(name: str, index: int) -> str:
    n = name.lower()
    if n.startswith("fa") or "act" in n:
        return "actuator"
    if n.startswith("fs") or "sens" in n:
        return "sensor"
    return ("actuator", "sensor")[index] if index < 2 else "fault"


def _unit(units: tuple[str, ...], i: int) -> str:
    """Unit ``i`` for display (``rad/s^2`` shown as ``rad/s²``), empty when absent."""
    unit = units[i] if i < len(units) and units[i] else ""
    return unit.replace("^2", "²")


def _run_tag(run: _Run) -> str:
    """``"<label> (<method>, β = <beta>)"``, without repeating a label equal to the method."""
    method = _method_text(run.summary)
    if run.label == _get(run.summary, "synthesis", "method"):
        return method
    return f"{run.label} ({method})"


def _method_text(summary: dict[str, Any]) -> str:
    method = _get(summary, "synthesis", "method")
    beta = _get(summary, "synthesis", "beta")
    text = _fmt(method)
    if not _missing(beta):
        text += f", β = {_fmt(beta)}"
    return text


# --------------------------------------------------------------------------- figures


def _new_figure(
    figsize: tuple[float, float],
    nrows: int = 1,
    ncols: int = 1,
    *,
    margins: dict[str, float] | None = None,
    **kw: Any,
):
    """A figure drawn by the Agg canvas, outside pyplot (no global state).

    With ``margins`` (``subplots_adjust`` fractions) the layout is fixed, about 1.5 x
    faster to render than matplotlib's constrained layout, which is kept for the one
    figure whose content varies most (``main.png``).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, layout=None if margins else "constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=False, **kw)
    if margins:
        fig.subplots_adjust(**margins)
    return fig, axes


def _shade(ax, windows: list[FaultWindow], fault_names: tuple[str, ...], only: str | None = None):
    """Shade each fault window, one colour per fault channel, labelled once per channel."""
    seen: set[str] = set()
    for w in windows:
        if only is not None and w.name != only:
            continue
        j = fault_names.index(w.name) if w.name in fault_names else len(fault_names)
        ax.axvspan(
            w.onset_s,
            w.end_s,
            color=_FAULT_COLOURS[j % len(_FAULT_COLOURS)],
            alpha=0.10,
            lw=0,
            label=None if w.name in seen else f"{w.name} active",
        )
        seen.add(w.name)


def _save(fig, path: Path) -> None:
    fig.savefig(path, dpi=_DPI)


def _figure_legend(fig, axes, ncols: int = 4, *, fixed: bool = False) -> None:
    """One legend for the whole figure, below the axes: it never hides a curve.

    (``loc="best"`` inside the axes would also cost seconds on long runs.)
    """
    handles, labels = [], []
    for ax in np.ravel(axes):
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    if not handles:
        return
    ncols = min(ncols, len(labels))
    if fixed:
        fig.legend(
            handles,
            labels,
            loc="lower center",
            bbox_to_anchor=(0.5, 0.0),
            ncols=ncols,
            fontsize=8,
            frameon=False,
        )
    else:
        fig.legend(
            handles, labels, loc="outside lower center", ncols=ncols, fontsize=8, frameon=False
        )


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
    fig, axes = _new_figure(
        (9.0, 3.6), margins={"left": 0.085, "right": 0.985, "top": 0.9, "bottom": 0.26}
    )
    ax = axes[0, 0]
    _shade(ax, windows, fault_names, only)
    ax.plot(t, true, color="black", lw=1.6, label=true_label)
    ax.plot(t, est, color="tab:blue", lw=1.1, ls="--", label="observer estimate")
    ax.set(xlabel="time [s]", ylabel=ylabel, xlim=(t[0], t[-1]))
    ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=11, y=0.985)
    _figure_legend(fig, axes, fixed=True)
    _save(fig, path)


def _zoom_figure(path: Path, run: _Run, fault: dict[str, Any]) -> bool:
    """Settling of one fault onset against the 5 % band; False if it cannot be drawn."""
    rec = run.record
    name = fault.get("name")
    onset = fault.get("onset_s")
    if name not in rec.fault_names or _missing(onset):
        return False
    j = rec.fault_names.index(name)
    t = np.asarray(rec.t, dtype=float)
    settle, bound = fault.get("settle_time_s"), fault.get("settle_bound_s")
    span = max(0.6, 2.0 * (bound if not _missing(bound) else CLAIMED_SETTLE_S))
    if not _missing(settle):
        span = max(span, 1.5 * settle)
    sel = (t >= onset - 0.2 * span) & (t <= onset + span)
    if sel.sum() < 2:
        return False
    ts, ft, fe = t[sel], rec.f_true[sel, j], rec.f_est[sel, j]

    magnitude = fault.get("magnitude")
    if _missing(magnitude) or magnitude == 0:
        before = rec.f_true[max(np.searchsorted(t, onset) - 1, 0), j]
        after = rec.f_true[min(np.searchsorted(t, onset + 1e-9), len(t) - 1), j]
        magnitude = after - before
    band = SETTLE_BAND * abs(float(magnitude))
    unit = _unit(rec.fault_units, j)
    band_label = f"±{SETTLE_BAND:.0%} of the step ({band:.3g} {unit})".replace(" )", ")")

    fig, axes = _new_figure(
        (8.0, 5.4),
        2,
        1,
        sharex=True,
        height_ratios=[2, 1],
        margins={"left": 0.1, "right": 0.98, "top": 0.93, "bottom": 0.2, "hspace": 0.08},
    )
    top, bottom = axes[0, 0], axes[1, 0]
    _shade(top, rec.windows, rec.fault_names, only=name)
    if band > 0:
        top.fill_between(ts, ft - band, ft + band, color="tab:green", alpha=0.18, label=band_label)
        bottom.axhspan(-band, band, color="tab:green", alpha=0.18, label=band_label)
    top.plot(ts, ft, color="black", lw=1.6, label=f"injected {name}")
    top.plot(ts, fe, color="tab:blue", lw=1.2, ls="--", label="estimate")
    bottom.plot(ts, fe - ft, color="tab:blue", lw=1.2, label="estimate - injected")
    for ax in (top, bottom):
        ax.axvline(onset, color="gray", lw=1.0, ls=":", label="onset")
        if not _missing(bound):
            ax.axvline(
                onset + bound, color="tab:red", lw=1.0, ls="-.", label=f"bound {bound:.3g} s"
            )
        if not _missing(settle):
            ax.axvline(
                onset + settle, color="tab:green", lw=1.4, label=f"settled after {settle:.3g} s"
            )
        ax.grid(alpha=0.3)
    settled = f"settled in {settle:.3g} s" if not _missing(settle) else "never settled"
    fig.suptitle(
        f"{run.label}: {name} change at t = {onset:.4g} s, {settled} "
        f"(bound {_fmt(bound, unit='s')}, {_verdict(fault.get('pass'))})",
        fontsize=11,
        y=0.985,
    )
    top.set(ylabel=f"{name} [{unit}]" if unit else name)
    bottom.set(
        xlabel="time [s]", ylabel=f"error [{unit}]" if unit else "error", xlim=(ts[0], ts[-1])
    )
    _figure_legend(fig, axes, ncols=4, fixed=True)
    _save(fig, path)
    return True


def _run_figures(run: _Run, out_dir: Path) -> None:
    rec, label = run.record, run.label
    t = np.asarray(rec.t, dtype=float)
    tag = _run_tag(run)
    fig_no = 1
    for j, name in enumerate(rec.fault_names):
        kind = _fault_kind(name, j)
        unit = _unit(rec.fault_units, j)
        file = f"{label}_fig{fig_no}_{_slug(name)}.png"
        caption = f"Fig. {fig_no} analogue: {kind} fault {name} and its estimate"
        _signal_figure(
            out_dir / file,
            t,
            rec.f_true[:, j],
            rec.f_est[:, j],
            title=f"{caption} ({tag})",
            ylabel=f"{name} [{unit}]" if unit else name,
            true_label=f"injected {name}",
            windows=rec.windows,
            fault_names=rec.fault_names,
            only=name,
        )
        run.figures.append((caption, file))
        fig_no += 1
    for i, name in enumerate(rec.state_names):
        unit = _unit(rec.state_units, i)
        file = f"{label}_fig{fig_no}_{_slug(name)}.png"
        caption = f"Fig. {fig_no} analogue: {_pretty(name)} and its estimate"
        _signal_figure(
            out_dir / file,
            t,
            rec.z_true[:, i],
            rec.z_est[:, i],
            title=f"{caption} ({tag})",
            ylabel=f"{_pretty(name)} [{unit}]" if unit else _pretty(name),
            true_label=f"{_pretty(name)} (MuJoCo)",
            windows=rec.windows,
            fault_names=rec.fault_names,
        )
        run.figures.append((caption, file))
        fig_no += 1
    for k, fault in enumerate(run.summary.get("faults") or []):
        if not isinstance(fault, dict):
            continue
        file = f"{label}_zoom{k + 1:02d}_{_slug(str(fault.get('name')))}.png"
        if _zoom_figure(out_dir / file, run, fault):
            caption = (
                f"Zoom {k + 1}: {fault.get('name')} change at {_fmt(fault.get('onset_s'))} s "
                f"against the {SETTLE_BAND:.0%} band"
            )
            run.figures.append((caption, file))


def _main_figure(runs: list[_Run], path: Path) -> None:
    """Faults (injected vs each run's estimate) over their estimation errors."""
    first = runs[0].record
    names = first.fault_names or ("(no fault)",)
    fig, axes = _new_figure((11.0, 6.4), 2, len(names), sharex="col")
    for j, name in enumerate(names):
        top, bottom = axes[0, j], axes[1, j]
        unit = _unit(first.fault_units, j) if first.fault_names else ""
        kind = _fault_kind(name, j)
        for ax in (top, bottom):
            _shade(ax, first.windows, first.fault_names, only=name)
            ax.grid(alpha=0.3)
        if first.fault_names:
            top.plot(first.t, first.f_true[:, j], color="black", lw=1.8, label="injected fault")
        for r, run in enumerate(runs):
            rec = run.record
            if name not in rec.fault_names:
                continue
            jj = rec.fault_names.index(name)
            colour = _RUN_COLOURS[r % len(_RUN_COLOURS)]
            tag = _run_tag(run)
            top.plot(
                rec.t, rec.f_est[:, jj], color=colour, lw=1.1, ls="--", label=f"estimate, {tag}"
            )
            bottom.plot(rec.t, rec.f_est[:, jj] - rec.f_true[:, jj], color=colour, lw=1.0)
        ylabel = f"{name} [{unit}]" if unit else name
        clipped = ""
        if first.fault_names:
            # Transient peaks right after an onset can be 20x the step; clip the axes to
            # the fault's scale so the settled behaviour is readable, and say so.
            scale = float(np.nanmax(np.abs(first.f_true[:, j]))) or 1.0
            estimates = [run.record.f_est[:, run.record.fault_names.index(name)]
                         for run in runs if name in run.record.fault_names]
            peak = max(float(np.nanmax(np.abs(e))) for e in estimates) if estimates else 0.0
            if np.isfinite(peak) and peak > 2.0 * scale:
                top.set_ylim(-1.0 * scale, 2.0 * scale)
                bottom.set_ylim(-0.5 * scale, 0.5 * scale)
                clipped = f"axes clipped: transient peaks reach {peak:.3g} {unit}"
                top.text(0.01, 0.97, clipped, transform=top.transAxes, fontsize=8,
                         va="top", color="0.3")
        top.set(title=f"{kind.capitalize()} fault {name}: injected vs estimated", ylabel=ylabel)
        bottom.set(
            title=f"{kind.capitalize()} fault estimation error (estimate - injected)",
            xlabel="time [s]",
            ylabel=f"error [{unit}]" if unit else "error",
        )
    fig.suptitle(
        "T-S descriptor observer on the MuJoCo flexible-joint robot: fault estimation", fontsize=12
    )
    _figure_legend(fig, axes, ncols=3)
    _save(fig, path)


# --------------------------------------------------------------------------- claims


def _max_weight_mismatch(record: RunRecord) -> float | None:
    diff = np.abs(np.asarray(record.mu_true, dtype=float) - np.asarray(record.mu_est, dtype=float))
    diff = diff[np.isfinite(diff)]
    return float(diff.max()) if diff.size else None


def _settle_times(summary: dict[str, Any]) -> tuple[list[float], int, list[float]]:
    """Finite settle times, count of onsets that never settled, settle bounds."""
    times, unsettled, bounds = [], 0, []
    for fault in summary.get("faults") or []:
        if not isinstance(fault, dict):
            continue
        s, b = fault.get("settle_time_s"), fault.get("settle_bound_s")
        if _missing(s):
            unsettled += 1
        else:
            times.append(float(s))
        if not _missing(b):
            bounds.append(float(b))
    return times, unsettled, bounds


def _claim_rows(runs: list[_Run]) -> list[list[str]]:
    rows: list[list[str]] = []

    # (1) Theorem (31) feasible at beta = 0.5.
    results: dict[tuple[str, str, str], list[str]] = {}
    for run in runs:
        th = run.summary.get("paper_theorem")
        key = (
            _fmt(_get(th, "feasible")),
            _fmt(_get(th, "status")),
            _fmt(_get(th, "reason")),
        )
        results.setdefault(key, []).append(run.label)
    for (feasible, status, reason), labels in results.items():
        th = next(r.summary.get("paper_theorem") for r in runs if r.label == labels[0])
        beta = _fmt(_get(th, "beta"))
        eig = _fmt(_get(th, "max_block_eigenvalue"))
        measured = (
            f"feasible: {feasible} (β = {beta}, status {status}, "
            f"max block eigenvalue {eig}); reason: {reason}"
        )
        if feasible == "n/a":
            verdict = "n/a"
        elif feasible == "yes":
            verdict = "reproduced"
        else:
            verdict = "**not reproduced**: the LMI (31) is infeasible"
        who = "all runs" if len(labels) == len(runs) else ", ".join(labels)
        rows.append(["1", "Theorem (31) is feasible with β = 0.5", who, measured, verdict])

    # (2) Estimates catch up in about 0.3 s, per run (synthesis method).
    for run in runs:
        times, unsettled, bounds = _settle_times(run.summary)
        n = len(times) + unsettled
        bound = max(bounds) if bounds else None
        if n == 0:
            measured, verdict = "no fault onsets measured", "n/a"
        else:
            worst = max(times) if times else None
            measured = (
                f"max settle time over {n} onset(s): {_fmt(worst, unit='s')}"
                + (f", {unsettled} never settled" if unsettled else "")
                + f" (testbed bound {_fmt(bound, unit='s')})"
            )
            if _get(run.summary, "synthesis", "feasible") is False:
                verdict = "n/a: no observer (its synthesis was infeasible)"
            elif unsettled:
                verdict = "**not reproduced**: an estimate never settled"
            elif worst <= ABOUT_FACTOR * CLAIMED_SETTLE_S:
                verdict = "consistent"
            elif bound is not None and worst <= bound:
                verdict = "slower than 0.3 s, within the testbed bound"
            else:
                verdict = "**not reproduced**: slower than claimed"
        rows.append(
            [
                "2",
                "Estimates catch up in about 0.3 s",
                _run_tag(run),
                measured,
                verdict,
            ]
        )

    # (3) Valid with unmeasured premise variables.
    for run in runs:
        mismatch = _max_weight_mismatch(run.record)
        passed, sector = run.summary.get("pass"), run.summary.get("sector_ok")
        measured = (
            f"weights computed from the estimate; max |μ_true - μ_est| = {_fmt(mismatch)}; "
            f"run {_verdict(passed)}; sector |θ_l| ≤ π held: {_fmt(sector)}"
        )
        if _get(run.summary, "synthesis", "feasible") is False or mismatch is None:
            verdict = "n/a: no observer estimate in this run"
        elif _missing(passed):
            verdict = "n/a"
        elif sector is False:
            verdict = "**not covered**: the run left the sector"
        elif passed:
            verdict = "holds in this run"
        else:
            verdict = "**not reproduced**: the run failed its checks"
        rows.append(
            [
                "3",
                "Valid with unmeasured premise variables",
                _run_tag(run),
                measured,
                verdict,
            ]
        )
    return rows


# --------------------------------------------------------------------------- markdown


def _synthesis_rows(s: Any) -> list[list[str]]:
    keys = [
        ("method", "method", ""),
        ("beta", "β", ""),
        ("feasible", "feasible", ""),
        ("status", "solver status", ""),
        ("reason", "reason", ""),
        ("achieved_decay", "achieved decay rate", ""),
        ("max_block_eigenvalue", "max eigenvalue of the assembled blocks", ""),
        ("condition_number", "condition number of P", ""),
        ("solve_time_s", "solve time", "s"),
        ("solver", "solver", ""),
    ]
    return [[label, _fmt(_get(s, key), unit=unit)] for key, label, unit in keys]


def _gain_lines(gains: Any) -> list[str]:
    """One line per gain matrix, rows as nested lists."""
    if isinstance(gains, dict):
        return [f"{name} = {json.dumps(value)}" for name, value in gains.items()]
    return [json.dumps(gains)]


def _run_section(run: _Run, out_dir: Path) -> list[str]:
    s = run.summary
    lines = [f"## Run `{run.label}`", ""]
    timing = s.get("timing") if isinstance(s.get("timing"), dict) else {}
    lines += _table(
        ["item", "value"],
        [
            ["directory", f"`{os.path.relpath(run.directory, out_dir)}`"],
            ["scenario", _fmt(s.get("scenario"))],
            ["scenario file", f"`{s['scenario_file']}`" if s.get("scenario_file") else "n/a"],
            ["overall result", _verdict(s.get("pass"))],
            ["sector |θ_l| ≤ π held", _fmt(s.get("sector_ok"))],
            ["samples", str(run.record.n_samples)],
            ["horizon", _fmt(float(run.record.t[-1]) if run.record.n_samples else None, unit="s")],
            ["max |μ_true - μ_est|", _fmt(_max_weight_mismatch(run.record))],
            ["wall time", _fmt(_get(timing, "wall_s"), unit="s")],
            ["simulation time", _fmt(_get(timing, "simulate_s"), unit="s")],
            ["synthesis time", _fmt(_get(timing, "synthesis_s"), unit="s")],
        ],
    )
    rrds = sorted(run.directory.glob("*.rrd"))
    if rrds:
        rel = os.path.relpath(rrds[0], out_dir)
        lines += [f"Rerun recording: [`{rel}`]({rel}) (open with `rerun {rel}`).", ""]

    lines += ["### Observer synthesis", ""]
    lines += _table(["quantity", "value"], _synthesis_rows(s.get("synthesis")))
    gains = _get(s, "synthesis", "gains")
    if not _missing(gains):
        lines += [
            "<details><summary>Gains</summary>",
            "",
            "```text",
            *_gain_lines(gains),
            "```",
            "",
            "</details>",
            "",
        ]
    lines += ["### The paper's Theorem (31)", ""]
    lines += _table(["quantity", "value"], _synthesis_rows(s.get("paper_theorem")))

    lines += ["### Fault onsets and settling", ""]
    fault_rows = []
    for f in s.get("faults") or []:
        if isinstance(f, dict):
            fault_rows.append(
                [
                    _fmt(f.get("name")),
                    _fmt(f.get("onset_s"), ".4g", unit="s"),
                    _fmt(f.get("magnitude")),
                    _fmt(f.get("settle_time_s"), unit="s"),
                    _fmt(f.get("settle_bound_s"), unit="s"),
                    _verdict(f.get("pass")),
                ]
            )
    if fault_rows:
        lines += _table(
            ["fault", "onset", "magnitude", "settle time (5 % band)", "bound", "result"], fault_rows
        )
    else:
        lines += ["No fault onsets in this run.", ""]

    lines += ["### Signal metrics", ""]
    signals = s.get("signals") if isinstance(s.get("signals"), dict) else {}
    if signals:
        lines += _table(
            ["signal", "RMSE", "max |error| after settling", "bound", "result"],
            [
                [
                    f"`{name}`",
                    _fmt(_get(m, "rmse")),
                    _fmt(_get(m, "max_abs_error_after_settling")),
                    _fmt(_get(m, "bound")),
                    _verdict(_get(m, "pass")),
                ]
                for name, m in signals.items()
            ],
        )
    else:
        lines += ["No signal metrics in summary.json.", ""]

    lines += ["### Figures", ""]
    for caption, file in run.figures:
        lines += [f"**{_cell(caption)}**", "", f"![{_cell(caption)}]({file})", ""]
    return lines


def write_report(run_dirs: list[Path], out_dir: Path | None = None) -> Path:
    """Write ``report.md`` and its PNG figures for one or more runs.

    Parameters
    ----------
    run_dirs : list of Path
        Run directories, each holding ``summary.json`` and ``record.npz`` (as written by
        the runner); typically one per synthesis method on the same scenario.
    out_dir : Path, optional
        Where ``report.md`` and the figures go; default the first run directory.

    Returns
    -------
    Path
        The path of ``report.md``.

    Raises
    ------
    ValueError
        If no run directory is given, or one does not exist or lacks ``summary.json`` or
        ``record.npz`` (the message names the directory and the file).

    Notes
    -----
    Figures per run, prefixed with the run directory's name: ``fig1``/``fig2`` the
    faults (actuator, sensor), ``fig3``-``fig8`` the states, each against its estimate
    with the fault windows shaded (the analogues of the paper's Figs. 1-8), and
    ``zoomNN`` one per fault change listed in ``summary.json``. ``main.png`` overlays
    every run's fault estimates and errors. The claims table reads claim (1) from
    ``paper_theorem``, (2) from the settle times (a worst case within
    ``ABOUT_FACTOR`` x 0.3 s counts as "about 0.3 s"), (3) from the run's pass flag,
    its sector flag and the record's largest rule-weight mismatch.
    """
    directories = [Path(d) for d in run_dirs]
    if not directories:
        raise ValueError("write_report needs at least one run directory")
    loaded = [_load_run(d) for d in directories]
    out = Path(out_dir) if out_dir is not None else directories[0]
    out.mkdir(parents=True, exist_ok=True)

    runs = [
        _Run(directory=d, label=label, summary=summary, record=record, figures=[])
        for d, label, (summary, record) in zip(
            directories, _labels(directories), loaded, strict=True
        )
    ]
    for run in runs:
        _run_figures(run, out)
    _main_figure(runs, out / "main.png")

    scenarios = sorted({_fmt(r.summary.get("scenario")) for r in runs})
    lines = [
        "# Reproduction report",
        "",
        f"Scenario(s): {', '.join(scenarios)}. Runs: "
        + ", ".join(
            f"`{r.label}` ({_method_text(r.summary)}, {_verdict(r.summary.get('pass'))})"
            for r in runs
        )
        + ".",
        "",
        "![Fault estimation overview](main.png)",
        "",
        "## Claims of the paper and what this project measured",
        "",
        f"Claim 2 counts as consistent when the slowest settling (to within "
        f"{SETTLE_BAND:.0%} of the step) is at most {ABOUT_FACTOR:g} x {CLAIMED_SETTLE_S:g} s. "
        "Claim 3 concerns the observer weighting its rules with μ(estimate) because the "
        "premise (the link angle) is not measured; the mismatch column is the largest "
        "|μ_i(true state) - μ_i(estimate)| over the run.",
        "",
    ]
    lines += _table(
        ["#", "paper's claim", "run (method)", "measured here", "verdict"], _claim_rows(runs)
    )
    for run in runs:
        lines += _run_section(run, out)

    report = out / "report.md"
    report.write_text("\n".join(lines))
    return report
