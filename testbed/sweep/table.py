"""A sweep's table: one row per member, built from its summary, kept on disk as it grows.

Each member's measured columns are appended to a journal (``rows.jsonl``, one JSON
object per line with the member's key, flushed and synced) the moment it finishes; the
journal is what a resumed sweep reads, and a line cut short by a kill is ignored.
``table.parquet`` and ``table.csv`` are written from it, sorted by member index, each
through a temporary file and a rename so that neither is ever half written.

Columns: ``member``, ``key``, the varied values (one column per dotted path), ``expect``,
``pass``, ``meets_expectation``, ``failure``, per fault event ``settle_s.<fault>.<event>.<n>``
(the n-th such event of that fault), per fault signal ``error_after_settling.<fault>``
(and any other per-signal metric of :data:`SIGNAL_METRICS` the summary carries),
``sector_ok``, ``wall_s``.
"""

from __future__ import annotations

import json
import os
from collections import Counter
from pathlib import Path
from typing import Any

__all__ = [
    "JOURNAL",
    "SIGNAL_METRICS",
    "WALL_CLOCK_COLUMNS",
    "append_row",
    "failure_reason",
    "member_row",
    "open_journal",
    "read_journal",
    "read_table",
    "summary_row",
    "write_table",
]

JOURNAL, TABLE_PARQUET, TABLE_CSV = "rows.jsonl", "table.parquet", "table.csv"
#: Columns that measure the machine, not the member: left out of determinism checks.
WALL_CLOCK_COLUMNS = ("wall_s",)
#: Per-signal summary keys copied into the row (column ``<short>.<fault>``) when present.
SIGNAL_METRICS = {
    "max_abs_error_after_settling": "error_after_settling",
    "mean_error_after_settling": "bias",
}


def failure_reason(summary: dict) -> str | None:
    """Why a run failed, in one line (``None`` when it passed).

    The runner's own ``failure`` first (no observer, sector or region left), else the first
    fault event or signal that broke its bound, else MuJoCo's warnings.
    """
    if summary["pass"]:
        return None
    if summary.get("failure"):
        return summary["failure"]
    for f in summary["faults"]:
        if not f["pass"]:
            st = f["settle_time_s"]
            took = "never settled" if st is None else f"settled in {st:.3g} s"
            return (f"{f['name']} {f['event']} at {f['onset_s']:g} s: {took} "
                    f"(bound {f['settle_bound_s']:g} s)")
    for name, s in summary["signals"].items():
        if not s["pass"]:
            err = s["max_abs_error_after_settling"]
            got = "no settled sample" if err is None else f"{err:.3g}"
            return f"{name}: error after settling {got} (bound {s['bound']:.3g})"
    if summary.get("mujoco_warnings"):
        return f"MuJoCo warnings: {summary['mujoco_warnings']}"
    return "failed (no reason in the summary)"


def summary_row(summary: dict, fault_names: tuple[str, ...]) -> dict[str, Any]:
    """The measured columns of one member's row from its ``summary.json`` dict."""
    row: dict[str, Any] = {"pass": bool(summary["pass"]), "failure": failure_reason(summary)}
    seen: Counter = Counter()
    for f in summary["faults"]:
        n = seen[(f["name"], f["event"])]
        seen[(f["name"], f["event"])] += 1
        row[f"settle_s.{f['name']}.{f['event']}.{n}"] = f["settle_time_s"]
    for name in fault_names:
        signal = summary["signals"][name]
        for key, short in SIGNAL_METRICS.items():
            if key in signal:
                row[f"{short}.{name}"] = signal[key]
    row["sector_ok"] = bool(summary["sector_ok"])
    row["certified_region_ok"] = summary.get("certified_region_ok")
    row.update(_estimator_columns(summary.get("estimators") or {}, fault_names))
    row["wall_s"] = summary["timing"]["wall_s"]
    return row


def _estimator_columns(estimators: dict, fault_names: tuple[str, ...]) -> dict[str, Any]:
    """Per estimator (``ts`` and the baselines): the slowest settle, and per fault the error
    and bias after settling and the peak transient error (``<estimator>.<metric>.<fault>``),
    so a sweep compares estimators member by member."""
    out: dict[str, Any] = {}
    for name, e in estimators.items():
        out[f"{name}.slowest_settle_s"] = e["slowest_settle_s"]
        for fault in fault_names:
            signal = e["signals"][fault]
            out[f"{name}.error_after_settling.{fault}"] = signal["max_abs_error_after_settling"]
            out[f"{name}.bias.{fault}"] = signal.get("mean_error_after_settling")
            out[f"{name}.peak_transient_error.{fault}"] = e["peak_transient_error"][fault]
    return out


def _cell(value: Any) -> Any:
    """A varied value as a table cell: lists and tables as JSON text."""
    return json.dumps(value) if isinstance(value, (list, dict)) else value


def member_row(index: int, key: str, values: dict, expect: str, measured: dict) -> dict:
    """A whole row: identity, varied values, expectation and the measured columns."""
    row = {"member": index, "key": key}
    row.update({k: _cell(v) for k, v in values.items()})
    row["expect"] = expect
    row.update(measured)
    row["meets_expectation"] = measured["pass"] == (expect == "pass")
    return row


# ------------------------------------------------------------------------------ disk
def open_journal(out_dir: Path):
    """The journal opened for appending, after ending a line that a kill cut short."""
    path = Path(out_dir) / JOURNAL
    cut = path.is_file() and path.stat().st_size > 0 and not path.read_bytes().endswith(b"\n")
    fh = open(path, "a")  # the caller closes it
    if cut:
        fh.write("\n")
    return fh


def append_row(fh, row: dict) -> None:
    """Append one journal line (a key and measured columns) and push it to the disk."""
    fh.write(json.dumps(row, sort_keys=False) + "\n")
    fh.flush()
    os.fsync(fh.fileno())


def read_journal(out_dir: Path) -> dict[str, dict]:
    """The journal's measured columns by member key; a line cut short is skipped."""
    path = Path(out_dir) / JOURNAL
    rows: dict[str, dict] = {}
    if not path.is_file():
        return rows
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue  # a member interrupted while its line was written
        if isinstance(row, dict) and "key" in row:
            rows[row["key"]] = row
    return rows


def _columns(rows: list[dict]) -> dict[str, list]:
    """Column-wise values; a numeric column holding any float is all float."""
    names = list(dict.fromkeys(k for row in rows for k in row))
    columns = {n: [row.get(n) for row in rows] for n in names}
    for n, values in columns.items():
        present = [v for v in values if v is not None]
        numeric = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present)
        if present and numeric and any(isinstance(v, float) for v in present):
            columns[n] = [None if v is None else float(v) for v in values]
    return columns


def write_table(rows: list[dict], out_dir: Path) -> None:
    """Write ``table.parquet`` and ``table.csv`` (rows sorted by member), atomically."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    ordered = sorted(rows, key=lambda r: r["member"])
    empty = {"member": pa.array([], pa.int64())}
    table = pa.table(_columns(ordered)) if ordered else pa.table(empty)
    for name, write in ((TABLE_PARQUET, pq.write_table), (TABLE_CSV, pacsv.write_csv)):
        tmp = Path(out_dir) / f".{name}.tmp"
        write(table, tmp)
        os.replace(tmp, Path(out_dir) / name)


def read_table(out_dir: Path):
    """``table.parquet`` as a ``pyarrow.Table``."""
    import pyarrow.parquet as pq

    return pq.read_table(Path(out_dir) / TABLE_PARQUET)
