"""``testbed sweep``: every member of a sweep file.
"""

from __future__ import annotations

from pathlib import Path

from testbed.cli.common import add_no_cache

__all__ = [
    "add_parser",
    "command",
]


def add_parser(sub) -> None:
    swp = sub.add_parser("sweep", help="run every member of a sweep file; exit 0 when each "
                         "meets its expectation, 1 when not, 2 bad input")
    swp.add_argument("sweep", type=Path, help="sweep file (see scenarios/sweeps/)")
    swp.add_argument("--out", type=Path, default=None,
                     help="output directory, resumed if it exists (default: runs/sweeps/<name>/)")
    swp.add_argument("--workers", type=int, default=None, help="parallel members (default: CPUs)")
    swp.add_argument("--executor", choices=["local", "dask", "ray"], default="local",
                     help="where members run (default: a local process pool)")
    swp.add_argument("--address", default=None,
                     help="dask scheduler (tcp://...) or ray cluster (auto); default: local")
    swp.add_argument("--rrd", action="store_true", help="keep each member's Rerun recording")
    swp.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")
    add_no_cache(swp)


def command(args) -> int:
    from testbed.sweep.run import run_sweep
    from testbed.sweep.spec import load_sweep

    sweep = load_sweep(args.sweep)  # every member validated: a bad one is exit 2 here
    out = args.out if args.out is not None else Path("runs") / "sweeps" / sweep.name
    outcome = run_sweep(sweep, out, executor=args.executor, workers=args.workers,
                        address=args.address, keep_rrd=args.rrd, progress=not args.quiet)
    if not args.quiet:
        met = sum(r["meets_expectation"] for r in outcome.rows)
        print(f"sweep {sweep.name}: {len(outcome.rows)} members ({outcome.resumed} resumed), "
              f"{len(outcome.rows) - outcome.failed} passed, {met} met their expectation "
              f"-> {out}")
    return outcome.exit_code
