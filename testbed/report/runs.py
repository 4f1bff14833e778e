"""Loading the run directories a report is made from, every input checked first.

A run directory holds ``summary.json`` (read as a typed
:class:`~testbed.run.summary.RunSummary`) and ``record.npz`` (a
:class:`~testbed.run.record.RunRecord`), and possibly the run's ``.rrd``. :func:`load_runs`
reads and checks all of them before the caller writes anything.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from testbed.errors import BadInputError
from testbed.report.claims import RunEvidence, max_weight_mismatch
from testbed.report.text import run_tag, slug
from testbed.run.record import RunRecord
from testbed.run.summary import RunSummary, load_summary

__all__ = ["RUN_FILES", "ReportRun", "load_run", "load_runs", "overview_runs", "run_labels"]

RUN_FILES = ("summary.json", "record.npz")
"""The files every run directory must hold."""


@dataclass
class ReportRun:
    """One run directory, loaded.

    Attributes
    ----------
    directory : Path
    label : str
        Unique prefix of this run's figure files (the directory name).
    summary, record : the run's ``summary.json`` and ``record.npz``.
    recording : Path or None
        The run's ``.rrd`` (the first in name order), if the directory has one.
    figures : list of (caption, file name)
        Filled in when the figures are drawn.
    """

    directory: Path
    label: str
    summary: RunSummary
    record: RunRecord
    recording: Path | None = None
    figures: list[tuple[str, str]] = field(default_factory=list)

    @property
    def tag(self) -> str:
        """``"<label> (<method>, β = <beta>)"``."""
        return run_tag(self.label, self.summary.synthesis)

    def evidence(self) -> RunEvidence:
        """What the claims read from this run."""
        return RunEvidence(
            label=self.label,
            tag=self.tag,
            summary=self.summary,
            weight_mismatch=max_weight_mismatch(self.record.mu_true, self.record.mu_est),
        )


def load_run(directory: Path) -> tuple[RunSummary, RunRecord]:
    """The summary and the record of one run directory.

    Raises
    ------
    BadInputError
        The directory does not exist, lacks a file, or a file is malformed (one line
        naming the directory or file, and the field).
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise BadInputError(f"{directory}: no such run directory")
    for name in RUN_FILES:
        if not (directory / name).is_file():
            raise BadInputError(f"{directory}: not a run directory (no {name})")
    summary = load_summary(directory / "summary.json")
    return summary, RunRecord.load_npz(directory / "record.npz")


def run_labels(directories: list[Path]) -> list[str]:
    """File-name prefixes: the directory names, made unique."""
    labels: list[str] = []
    for d in directories:
        base = slug(Path(d).resolve().name)
        label, i = base, 2
        while label in labels:
            label, i = f"{base}_{i}", i + 1
        labels.append(label)
    return labels


def load_runs(directories: list[Path]) -> list[ReportRun]:
    """Load and check every run directory (nothing is written).

    Raises
    ------
    BadInputError
        No directory given, or one of them is not a valid run (see :func:`load_run`).
    """
    directories = [Path(d) for d in directories]
    if not directories:
        raise BadInputError("write_report needs at least one run directory")
    runs = []
    for d, label in zip(directories, run_labels(directories), strict=True):
        summary, record = load_run(d)
        rrds = sorted(d.glob("*.rrd"))
        runs.append(ReportRun(directory=d, label=label, summary=summary, record=record,
                              recording=rrds[0] if rrds else None))
    return runs


def overview_runs(runs: list[ReportRun]) -> list[ReportRun]:
    """The runs ``main.png`` overlays: those with the first run's faults and fault windows.

    Its injected faults and shaded windows are the first run's; a run of another
    scenario (other windows) would be drawn against faults it never had.
    """
    first = runs[0].record
    key = (first.fault_names, [(w.name, w.kind, w.onset_s, w.end_s, w.magnitude)
                               for w in first.windows])
    return [r for r in runs
            if (r.record.fault_names, [(w.name, w.kind, w.onset_s, w.end_s, w.magnitude)
                                       for w in r.record.windows]) == key]
