"""``testbed report``: report.md with figures from run directories.
"""

from __future__ import annotations

from pathlib import Path

from testbed.errors import EXIT_OK
from testbed.errors import BadInputError as BadInput
from testbed.outdir import OutputDirectory, is_previous_report_entry

__all__ = [
    "add_parser",
    "command",
]


def add_parser(sub) -> None:
    rep = sub.add_parser("report", help="write report.md with figures from run directories")
    rep.add_argument("runs", nargs="*", type=Path,
                     help="run directories (default: every directory in runs/)")
    rep.add_argument("--out", type=Path, default=None, help="report directory")


def command(args) -> int:
    from testbed.report import write_report

    runs = list(args.runs)
    if not runs:
        root = Path("runs")
        runs = sorted(p for p in root.iterdir() if (p / "summary.json").is_file()) \
            if root.is_dir() else []
        if not runs:
            raise BadInput("report: no run directories given and none found in runs/ "
                           "(run `testbed run` first)")
    out = args.out if args.out is not None else (Path("runs") / "report")
    output = OutputDirectory(out, "--out", is_previous_report_entry)
    with output as tmp:  # a sibling of `out`: the report's relative links stay right
        write_report(runs, tmp)
    print(out / "report.md")
    return EXIT_OK
