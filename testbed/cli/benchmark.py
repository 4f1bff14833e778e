"""``testbed benchmark``: every estimator on the test set, calibrated, and the leaderboard.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "add_parser",
    "command",
]


def add_parser(sub) -> None:
    bm = sub.add_parser("benchmark", help="calibrate every estimator, run it on the "
                        "held-out test set, write the leaderboard; exit 0 written, 1 a member "
                        "failed, 2 bad input")
    bm.add_argument("--test", type=Path, default=None,
                    help="test set (a sweep file; default: scenarios/benchmark/faults_test.toml)")
    bm.add_argument("--calibration", type=Path, default=None,
                    help="calibration file (default: scenarios/calibration/benchmark.toml)")
    bm.add_argument("--estimators", default=None,
                    help="comma-separated baselines beside the T-S observer, e.g. "
                    "ekf,kalman,examples/luenberger.py:Luenberger (default: the files')")
    bm.add_argument("--out", type=Path, default=Path("runs") / "benchmark",
                    help="output folder, resumed if it exists (default: runs/benchmark/)")
    bm.add_argument("--workers", type=int, default=None, help="parallel members (default: CPUs)")
    bm.add_argument("--executor", choices=["local", "dask", "ray"], default="local",
                    help="where members run (default: a local process pool)")
    bm.add_argument("--address", default=None,
                    help="dask scheduler (tcp://...) or ray cluster (auto); default: local")
    bm.add_argument("--quiet", action="store_true", help="no progress bars, no table")


def _estimators(text: str | None) -> tuple[str, ...] | None:
    from testbed.errors import BadInputError

    if text is None:
        return None
    names = tuple(s.strip() for s in text.split(",") if s.strip())
    if len(set(names)) != len(names):
        raise BadInputError(f"--estimators: an estimator is named twice in {text!r}")
    return names


def command(args) -> int:
    from testbed.benchmark.bench import (
        DEFAULT_CALIBRATION,
        DEFAULT_TEST,
        load_benchmark,
        run_benchmark,
    )
    from testbed.benchmark.leaderboard import leaderboard_markdown
    from testbed.errors import EXIT_OK, BadInputError
    from testbed.sweep.executors import check_executor

    check_executor(args.executor, args.workers, args.address)
    bm = load_benchmark(args.test or DEFAULT_TEST, args.calibration or DEFAULT_CALIBRATION,
                        _estimators(args.estimators))
    if args.out.exists() and not args.out.is_dir():
        raise BadInputError(f"--out {args.out}: exists and is not a folder")
    result = run_benchmark(bm, args.out, executor=args.executor, workers=args.workers,
                           address=args.address, progress=not args.quiet)
    if not args.quiet:
        text = leaderboard_markdown([r for r in result["rows"] if r["fault_class"] == "all"],
                                    result["meta"])
        print(text.split("## Detection per fault class")[0].rstrip())
        print(f"-> {args.out / 'leaderboard.md'}")
    return EXIT_OK
