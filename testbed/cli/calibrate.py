"""``testbed calibrate``: detection thresholds from fault-free members (docs/diagnosis.md).
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "add_parser",
    "command",
]


def add_parser(sub) -> None:
    cal = sub.add_parser("calibrate", help="thresholds for a target false-alarm rate from "
                         "fault-free members; exit 0 written, 1 a member failed, 2 bad input")
    cal.add_argument("calibration", type=Path,
                     help="calibration file (a sweep file with [calibrate]; see "
                     "scenarios/calibration/)")
    cal.add_argument("--out", type=Path, default=None,
                     help="thresholds file to write (default: runs/calibrate/<name>/<name>.toml)")
    cal.add_argument("--work", type=Path, default=None,
                     help="folder of the members' journal, resumed if it exists (default: "
                     "runs/calibrate/<name>/)")
    cal.add_argument("--workers", type=int, default=None, help="parallel members (default: CPUs)")
    cal.add_argument("--executor", choices=["local", "dask", "ray"], default="local",
                     help="where members run (default: a local process pool)")
    cal.add_argument("--address", default=None,
                     help="dask scheduler (tcp://...) or ray cluster (auto); default: local")
    cal.add_argument("--quiet", action="store_true", help="no progress bar, no summary")


def _check_out(out: Path) -> None:
    from testbed.errors import BadInputError

    if out.suffix != ".toml":
        raise BadInputError(f"--out {out}: a thresholds file ends in .toml")
    if out.exists() and not out.is_file():
        raise BadInputError(f"--out {out}: exists and is not a file")


def command(args) -> int:
    from testbed.benchmark.calibrate import calibrate, load_calibration
    from testbed.errors import EXIT_OK
    from testbed.sweep.executors import check_executor

    cal = load_calibration(args.calibration)  # every member validated: bad input is exit 2
    check_executor(args.executor, args.workers, args.address)
    folder = Path("runs") / "calibrate" / cal.name
    out = args.out if args.out is not None else folder / f"{cal.name}.toml"
    _check_out(out)
    result = calibrate(cal, out, args.work if args.work is not None else folder,
                       executor=args.executor, workers=args.workers, address=args.address,
                       progress=not args.quiet)
    if not args.quiet:
        prov = result.provenance
        print(f"calibrate {cal.name}: {prov['members']} members, {prov['windows']} windows of "
              f"{prov['window_s']:g} s ({prov['fault_free_hours']:.2f} fault-free hours), "
              f"target {prov['target_false_alarms_per_hour']:g} false alarm(s) per hour, "
              f"method {prov['method']} -> {out}")
        for est, per_fault in result.thresholds.items():
            cells = ", ".join(f"{f} {v:.4g}" for f, v in per_fault.items())
            print(f"  {est:10s} {cells}")
    return EXIT_OK
