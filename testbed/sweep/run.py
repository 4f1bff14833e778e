"""Running a sweep: members on an executor, rows on disk as they finish, resumable.

:func:`run_sweep` skips the members whose key already has a row in ``out_dir``'s journal,
runs the others on the chosen executor (at most twice its capacity submitted at a time, so
an interruption loses at most the members in flight), appends each row to the journal as
it arrives, and writes the table (Parquet and CSV, sorted by member: the same table
whatever the executor and the worker count, wall-clock columns aside), then
``sweep.md`` and the plots.
"""

from __future__ import annotations

import concurrent.futures as cf
import json
import sys
import time
from contextlib import ExitStack
from dataclasses import dataclass
from pathlib import Path

from testbed.errors import EXIT_FAIL, EXIT_OK, BadInputError, RunFailedError, SweepError
from testbed.outdir import check_target
from testbed.sweep.executors import check_executor, open_executor
from testbed.sweep.spec import Member, Sweep
from testbed.sweep.table import (
    JOURNAL,
    append_row,
    member_row,
    open_journal,
    read_journal,
    write_table,
)
from testbed.sweep.worker import run_member

__all__ = ["OUTPUT_NAMES", "SweepOutcome", "check_out_dir", "run_sweep"]

#: What a sweep writes into its directory; an existing one may hold only these.
OUTPUT_NAMES = (JOURNAL, "table.parquet", "table.csv", "sweep.md", "plots", "members")
TABLE_REFRESH_S = 5.0  # rewrite the table at most this often while members finish


@dataclass
class SweepOutcome:
    """A finished (or interrupted) sweep: its rows sorted by member, and what was done."""

    rows: list[dict]
    ran: int
    resumed: int

    @property
    def failed(self) -> int:
        """Members that did not pass."""
        return sum(not r["pass"] for r in self.rows)

    @property
    def exit_code(self) -> int:
        """0 when every member met its expectation, else 1."""
        return EXIT_OK if all(r["meets_expectation"] for r in self.rows) else EXIT_FAIL


def check_out_dir(out_dir: Path) -> None:
    """Refuse an ``out_dir`` that exists and holds anything but a sweep's outputs (checked
    by name and type: the folders ``plots``, ``members``, the other outputs files)."""
    check_target(out_dir, "--out", _is_sweep_output)


def _is_sweep_output(entry: Path) -> bool:
    if entry.is_symlink():
        return False
    if entry.name in ("plots", "members"):
        return entry.is_dir()
    return entry.is_file() and (entry.name in OUTPUT_NAMES or entry.name.endswith(".tmp"))


def _prebuild(sweep: Sweep) -> None:
    """Build the plant and the observer's model of every distinct member setting once.

    An MJCF that compiles but that the plant or the model builder refuses is bad input:
    found here, before any simulation, not as failed rows.
    """
    from testbed.run.build import build

    seen = set()
    for m in sweep.members:
        s = m.scenario
        key = json.dumps([s.plant.model_dump(mode="json"), s.model.model_dump(mode="json"),
                          s.sampling.model_dump(mode="json"), s.observer.discretisation],
                         sort_keys=True)
        if key in seen:
            continue
        seen.add(key)
        try:
            build(s)
        except (BadInputError, ValueError) as exc:
            msg = " ".join(str(exc).split())
            raise SweepError(f"{sweep.path}: member {m.index} ({m.label()}): {msg}") from None


def _progress_bar(total: int, initial: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="member", desc="sweep", file=sys.stderr,
                disable=not enabled, dynamic_ncols=True, smoothing=0.1)


def _save_recording(record, member: Member, out_dir: Path) -> None:
    from testbed.recording.log import write_recording

    folder = out_dir / "members"
    folder.mkdir(exist_ok=True)
    write_recording(record, folder / f"{member.key}.rrd", mjcf_path=member.scenario.mjcf_path())


def _row(member: Member, measured: dict) -> dict:
    """The table row of a member from its measured columns (journal lines hold only those)."""
    measured = {k: v for k, v in measured.items() if k != "key"}
    return member_row(member.index, member.key, member.values, member.scenario.expect, measured)


def _journal_rows(sweep: Sweep, out_dir: Path) -> dict[int, dict]:
    """Rows, by member index, of the members whose key the journal already holds."""
    measured = read_journal(out_dir)
    return {m.index: _row(m, measured[m.key]) for m in sweep.members if m.key in measured}


def _drain(executor, todo: list[Member], twins: dict[str, list[Member]], rows: dict,
           journal, bar, out_dir: Path, keep_rrd: bool) -> None:
    """Submit ``todo`` (bounded), and record each member's row as it finishes.

    ``twins[key]`` are all the members with that key (identical scenarios, e.g. a choice
    drawn twice): one run gives each of them its row.
    """
    queue = iter(todo)
    pending: dict[cf.Future, Member] = {}
    limit = 2 * executor.capacity
    last_write = time.monotonic()
    while True:
        while len(pending) < limit and (m := next(queue, None)) is not None:
            pending[executor.submit(run_member, m.scenario, keep_rrd)] = m
        if not pending:
            return
        finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
        for future in finished:
            m = pending.pop(future)
            try:
                measured, record = future.result()
            except Exception as exc:  # a worker died or a bug: stop, the journal keeps the rest
                raise RunFailedError(f"member {m.index} ({m.label()}): the executor failed: "
                                     f"{type(exc).__name__}: {exc}") from exc
            if record is not None:
                _save_recording(record, m, out_dir)
            append_row(journal, {"key": m.key, **measured})
            for twin in twins[m.key]:
                rows[twin.index] = _row(twin, measured)
            bar.update(len(twins[m.key]))
            bar.set_postfix(failed=sum(not r["pass"] for r in rows.values()), refresh=False)
        if time.monotonic() - last_write > TABLE_REFRESH_S:
            write_table(list(rows.values()), out_dir)
            last_write = time.monotonic()


def run_sweep(sweep: Sweep, out_dir: Path, *, executor: str = "local",
              workers: int | None = None, address: str | None = None,
              keep_rrd: bool = False, progress: bool = True,
              report: bool = True) -> SweepOutcome:
    """Run every member of ``sweep`` not already in ``out_dir``, and write the outputs.

    Parameters
    ----------
    sweep : Sweep
        From :func:`testbed.sweep.load_sweep` (every member already validated).
    out_dir : Path
        Created if needed; an existing sweep directory is resumed.
    executor, workers, address
        See :func:`testbed.sweep.executors.open_executor`.
    keep_rrd : bool
        Write each member's Rerun recording to ``out_dir/members/<key>.rrd``.
    progress : bool
        A progress bar on stderr (members done, failures, ETA).
    report : bool
        Write ``sweep.md`` and the plots once every member has run.

    Returns
    -------
    SweepOutcome
        On an interruption (Ctrl-C) the table of the members done so far is written and
        the ``KeyboardInterrupt`` propagates.
    """
    check_executor(executor, workers, address)
    check_out_dir(out_dir)
    _prebuild(sweep)
    rows = _journal_rows(sweep, out_dir)
    resumed = len(rows)
    twins: dict[str, list[Member]] = {}
    for m in sweep.members:
        twins.setdefault(m.key, []).append(m)
    todo = [ms[0] for ms in twins.values() if ms[0].index not in rows]
    with ExitStack() as stack:
        # The executor first: a cluster that cannot be reached leaves nothing written.
        ex = stack.enter_context(open_executor(executor, workers, address)) if todo else None
        out_dir.mkdir(parents=True, exist_ok=True)
        try:
            with open_journal(out_dir) as journal, \
                    _progress_bar(len(sweep.members), resumed, progress) as bar:
                if ex is not None:
                    _drain(ex, todo, twins, rows, journal, bar, out_dir, keep_rrd)
        finally:
            # From the journal, not from memory: an interruption between a member's
            # journal line and its entry in ``rows`` must not leave the table a row short.
            rows = _journal_rows(sweep, out_dir)
            write_table(list(rows.values()), out_dir)
    outcome = SweepOutcome(rows=sorted(rows.values(), key=lambda r: r["member"]),
                           ran=len(todo), resumed=resumed)
    if report:
        from testbed.sweep.plots import write_plots
        from testbed.sweep.report import write_markdown

        write_markdown(sweep, outcome.rows, out_dir / "sweep.md")
        write_plots(sweep, outcome.rows, out_dir / "plots")
    return outcome
