"""Members of a sweep through any member function, on the sweep's executors, resumable.

``testbed sweep`` runs :func:`testbed.sweep.worker.run_member` on every member; calibration
runs another function (it needs the window maxima of the fault estimates, not the summary
row). :func:`run_members` runs ``fn(scenario, *args)`` for every member whose journal key
is not yet in ``journal_dir/rows.jsonl``, appending each result as it arrives (the sweep's
journal format, :mod:`testbed.sweep.table`), so an interrupted run resumes where it
stopped and loses at most the members in flight.
"""

from __future__ import annotations

import concurrent.futures as cf
import sys
from collections.abc import Callable
from pathlib import Path

from testbed.errors import RunFailedError
from testbed.sweep.executors import open_executor
from testbed.sweep.spec import Member
from testbed.sweep.table import append_row, open_journal, read_journal

__all__ = ["run_members"]


def run_members(members: list[Member], keys: dict[int, str], fn: Callable, args: tuple,
                journal_dir: Path, *, executor: str = "local", workers: int | None = None,
                address: str | None = None, progress: bool = True,
                desc: str = "members") -> dict[int, dict]:
    """``fn(member.scenario, *args)`` for every member not in the journal; every result.

    Parameters
    ----------
    members : the members to run.
    keys : member index -> journal key (what the result depends on; members sharing a key
        are run once).
    fn : a picklable function returning a JSON-serialisable dict.
    args : further arguments of ``fn`` (picklable).
    journal_dir : where ``rows.jsonl`` is kept (created).
    executor, workers, address : see :func:`testbed.sweep.executors.open_executor`.

    Returns
    -------
    dict
        member index -> its result (read back from the journal).
    """
    journal_dir.mkdir(parents=True, exist_ok=True)
    done = read_journal(journal_dir)
    todo: dict[str, Member] = {}
    for m in members:
        if keys[m.index] not in done:
            todo.setdefault(keys[m.index], m)
    if todo:
        _drain(list(todo.items()), fn, args, journal_dir, executor, workers, address,
               progress, desc, total=len(set(keys.values())),
               initial=len(set(keys.values())) - len(todo))
    done = read_journal(journal_dir)
    return {m.index: done[keys[m.index]] for m in members}


def _drain(todo: list[tuple[str, Member]], fn: Callable, args: tuple, journal_dir: Path,
           executor: str, workers: int | None, address: str | None, progress: bool,
           desc: str, *, total: int, initial: int) -> None:
    from tqdm import tqdm

    queue = iter(todo)
    with open_executor(executor, workers, address) as ex, open_journal(journal_dir) as journal, \
            tqdm(total=total, initial=initial, unit="member", desc=desc, file=sys.stderr,
                 disable=not progress, dynamic_ncols=True) as bar:
        pending: dict[cf.Future, tuple[str, Member]] = {}
        while True:
            while len(pending) < 2 * ex.capacity and (item := next(queue, None)) is not None:
                pending[ex.submit(fn, item[1].scenario, *args)] = item
            if not pending:
                return
            finished, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for future in finished:
                key, m = pending.pop(future)
                try:
                    result = future.result()
                except Exception as exc:
                    raise RunFailedError(f"member {m.index} ({m.label()}): the executor "
                                         f"failed: {type(exc).__name__}: {exc}") from exc
                append_row(journal, {"key": key, **result})
                bar.update(1)
