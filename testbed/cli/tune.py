"""``testbed tune``: tune every estimator of a tune file on its design set.
"""

from __future__ import annotations

from pathlib import Path

from testbed.cli.common import add_no_cache

__all__ = [
    "add_parser",
    "command",
]


def add_parser(sub) -> None:
    tun = sub.add_parser("tune", help="tune estimators on a design set (Optuna, resumable); "
                         "exit 0 done, 2 bad input")
    tun.add_argument("tune", type=Path, help="tune file (see scenarios/tune/)")
    tun.add_argument("--out", type=Path, default=None,
                     help="output directory, resumed if it exists (default: runs/tune/<name>/)")
    tun.add_argument("--trials", type=int, default=None,
                     help="trials per estimator (default: the tune file's)")
    tun.add_argument("--workers", type=int, default=None, help="parallel runs (default: CPUs)")
    tun.add_argument("--executor", choices=["local", "dask", "ray"], default="local",
                     help="where member runs go (default: a local process pool)")
    tun.add_argument("--address", default=None,
                     help="dask scheduler (tcp://...) or ray cluster (auto); default: local")
    tun.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")
    add_no_cache(tun)


def command(args) -> int:
    from testbed.errors import EXIT_OK
    from testbed.tune.output import write_outputs
    from testbed.tune.run import run_tune
    from testbed.tune.spec import load_tune

    spec = load_tune(args.tune)  # every field, set and estimator checked: exit 2 here
    out = args.out if args.out is not None else Path("runs") / "tune" / spec.name
    studies = run_tune(spec, out, trials=args.trials, executor=args.executor,
                       workers=args.workers, address=args.address, progress=not args.quiet)
    written = write_outputs(spec, studies, out)
    if not args.quiet:
        for name, s in studies.items():
            print(f"tune {spec.name}: {name}: best trial {s.best['number']} of "
                  f"{len(s.trials)}, objective {s.best['value']:.4g} -> {written[name]}")
    return EXIT_OK
