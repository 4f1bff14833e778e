"""The text of ``report.md``: the claims table and one section per run.

Pure: it formats loaded runs (:class:`~testbed.report.runs.ReportRun`, their figures
already drawn) and claim rows into lines; writing the file is the caller's job.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from testbed.report.claims import (
    ABOUT_FACTOR,
    CLAIMED_SETTLE_S,
    SETTLE_BAND,
    ClaimRow,
    max_weight_mismatch,
)
from testbed.report.runs import ReportRun, overview_runs
from testbed.report.sections import fault_units, summary_lines
from testbed.report.text import cell, fmt, method_text, table, verdict
from testbed.run.summary import RunSummary, SynthesisSummary, sector_text

__all__ = ["report_markdown", "run_section"]

_SYNTHESIS_ROWS = (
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
)


def _synthesis_rows(s: SynthesisSummary | None) -> list[list[str]]:
    return [[label, fmt(None if s is None else getattr(s, key), unit=unit)]
            for key, label, unit in _SYNTHESIS_ROWS]


def _beside(path: Path, out_dir: Path) -> str | None:
    """``path`` relative to the report's folder, when it lies there or in the folder around
    it (``../paper`` from ``runs/report``); None further away (``runs/`` seen from
    ``docs/report``, or the folder a report was made in): a committed report must not
    link files a fresh clone lacks, nor climb out of the repository."""
    rel = os.path.relpath(path, out_dir)
    return None if Path(rel).parts[:2] == ("..", "..") else rel


def _recording_lines(run: ReportRun, out_dir: Path) -> list[str]:
    """The link to the run's ``.rrd``, or where it is when the report is elsewhere."""
    if run.recording is None:
        return []
    rel = _beside(run.recording, out_dir)
    if rel is None:
        return [f"Rerun recording: `{run.recording.name}` in the run directory "
                f"`{run.directory.name}`, not shipped with this report (`testbed run` writes "
                "it there; open it with `rerun`).", ""]
    return [f"Rerun recording: [`{rel}`]({rel}) (open with `rerun {rel}`).", ""]


def _overview_rows(run: ReportRun, out_dir: Path) -> list[list[str]]:
    s, rec = run.summary, run.record
    directory = _beside(run.directory, out_dir)
    return [
        ["directory", f"`{directory}`" if directory is not None
         else f"`{run.directory.name}` (not beside this report)"],
        ["scenario", fmt(s.scenario)],
        ["scenario file", f"`{s.scenario_file}`" if s.scenario_file else "n/a"],
        ["overall result", verdict(s.passed)],
        [f"sector |θ_l| ≤ {sector_text(s, 'π')} held", fmt(s.sector_ok)],
        ["samples", str(rec.n_samples)],
        ["horizon", fmt(float(rec.t[-1]) if rec.n_samples else None, unit="s")],
        ["max |μ_true - μ_est|", fmt(max_weight_mismatch(rec.mu_true, rec.mu_est))],
        ["wall time", fmt(s.timing.wall_s, unit="s")],
        ["simulation time", fmt(s.timing.simulate_s, unit="s")],
        ["synthesis time", fmt(s.timing.synthesis_s, unit="s")],
    ]


def _synthesis_lines(s: RunSummary) -> list[str]:
    lines = ["### Observer synthesis", ""]
    lines += table(["quantity", "value"], _synthesis_rows(s.synthesis))
    if s.synthesis.gains is not None:
        lines += ["<details><summary>Gains</summary>", "", "```text",
                  json.dumps(s.synthesis.gains), "```", "", "</details>", ""]
    lines += ["### The paper's Theorem (31)", ""]
    return lines + table(["quantity", "value"], _synthesis_rows(s.paper_theorem))


def _fault_lines(s: RunSummary, units: dict[str, str]) -> list[str]:
    """One row per fault event: an onset or an end, its band and its settling."""
    lines = ["### Fault events and settling", ""]
    rows = [[fmt(f.name), f.event, fmt(f.time_s, ".4g", unit="s"),
             fmt(f.magnitude, unit=units.get(f.name, "")),
             fmt(f.band, unit=units.get(f.name, "")), fmt(f.settle_time_s, unit="s"),
             fmt(f.settle_bound_s, unit="s"), verdict(f.passed)]
            for f in s.faults]
    if not rows:
        return lines + ["No fault events in this run.", ""]
    header = ["fault", "event", "time", "magnitude", "band", "settle time", "bound", "result"]
    return lines + table(header, rows)


def _signal_lines(s: RunSummary) -> list[str]:
    lines = ["### Signal metrics", ""]
    if not s.signals:
        return lines + ["No signal metrics in summary.json.", ""]
    rows = [[f"`{name}`", fmt(m.rmse), fmt(m.max_abs_error_after_settling),
             fmt(m.mean_error_after_settling), fmt(m.bound), verdict(m.passed)]
            for name, m in s.signals.items()]
    return lines + table(["signal", "RMSE", "max |error| after settling",
                          "mean error (bias) after settling", "bound", "result"], rows)


def run_section(run: ReportRun, out_dir: Path) -> list[str]:
    """The ``## Run`` section of one run: overview, synthesis, faults, signals, the
    estimators compared, the certificate, plant against model, figures."""
    lines = [f"## Run `{run.label}`", ""]
    lines += table(["item", "value"], _overview_rows(run, out_dir))
    lines += _recording_lines(run, out_dir)
    lines += _synthesis_lines(run.summary)
    rec = run.record
    units = fault_units(rec)
    lines += _fault_lines(run.summary, units)
    lines += _signal_lines(run.summary)
    lines += summary_lines(run.summary, units)
    lines += ["### Figures", ""]
    for caption, file in run.figures:
        lines += [f"**{cell(caption)}**", "", f"![{cell(caption)}]({file})", ""]
    return lines


def _overview_note(runs: list[ReportRun]) -> list[str]:
    """Which runs ``main.png`` shows, and which it leaves out (other fault windows)."""
    shown = overview_runs(runs)
    left = [r.label for r in runs if r.label not in {s.label for s in shown}]
    if not left:
        return []
    return [f"The overview shows {', '.join(f'`{r.label}`' for r in shown)}: the runs with "
            f"the fault windows of `{runs[0].label}`; "
            f"{', '.join(f'`{label}`' for label in left)} "
            f"{'injects' if len(left) == 1 else 'inject'} other faults (see "
            f"{'its section' if len(left) == 1 else 'their sections'}).", ""]


def report_markdown(runs: list[ReportRun], claims: list[ClaimRow], out_dir: Path) -> str:
    """The whole of ``report.md``."""
    scenarios = sorted({fmt(r.summary.scenario) for r in runs})
    lines = [
        "# Reproduction report",
        "",
        f"Scenario(s): {', '.join(scenarios)}. Runs: "
        + ", ".join(f"`{r.label}` ({method_text(r.summary.synthesis)}, "
                    f"{verdict(r.summary.passed)})" for r in runs)
        + ".",
        "",
        "![Fault estimation overview](main.png)",
        "",
        *_overview_note(runs),
        "## Claims of the paper and what this project measured",
        "",
        f"Claim 2 counts as consistent when the slowest settling after a fault event (an "
        f"onset or an end) is at most {ABOUT_FACTOR:g} x {CLAIMED_SETTLE_S:g} s; settled means "
        "within the event's band, `max(band_rel x |step|, band_abs)` from the scenario's "
        f"bounds (the paper's {SETTLE_BAND:.0%} of the step is `band_rel = {SETTLE_BAND:g}`). "
        "Claim 3 concerns the observer weighting its rules with μ(estimate) because the "
        "premise (the link angle) is not measured; the mismatch column is the largest "
        "|μ_i(true state) - μ_i(estimate)| over the run.",
        "",
    ]
    lines += table(["#", "paper's claim", "run (method)", "measured here", "verdict"],
                   [row.cells() for row in claims])
    for run in runs:
        lines += run_section(run, out_dir)
    return "\n".join(lines)
