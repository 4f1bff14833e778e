"""Cost of the shipped tune: trials per second on 2 workers (not a test).

Goal (issue 15, section 4): ``testbed tune scenarios/tune/default.toml`` with its design
set and budget finishes in at most 10 minutes on 2 cores. Runs the shipped tune file with
``--trials N`` (default: a few, for a quick figure; ``--trials 0`` for the file's full
budget) into a fresh directory, and prints the wall time, trials per second (a trial is
one estimator's settings scored on every design member) and member runs per second, and
the extrapolation to the file's budget; and the CPU time the member runs took in the
workers (``cpu_s`` of ``rows.jsonl``), which divided by the worker count is what the same
tune takes on that many idle cores (a shared machine's wall time is longer: the load
average at the start is printed).

    python benchmarks/bench_tune.py [--trials 4] [--workers 2] [--executor local]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from testbed.sweep.table import read_journal
from testbed.tune import load_tune
from testbed.tune.run import run_tune

REPO = Path(__file__).resolve().parents[1]
TUNE = REPO / "scenarios" / "tune" / "default.toml"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=4,
                        help="trials per estimator (0: the tune file's own budget)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--executor", choices=["local", "dask", "ray"], default="local")
    parser.add_argument("--tune", type=Path, default=TUNE)
    args = parser.parse_args()
    spec = load_tune(args.tune)
    trials = args.trials or spec.trials
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        run_tune(spec, Path(tmp) / "out", trials=trials, executor=args.executor,
                 workers=args.workers, progress=True)
        wall = time.perf_counter() - t0
        cpu = sum(r.get("cpu_s", 0.0) for r in read_journal(Path(tmp) / "out").values())
    n_est, n_members = len(spec.estimators), len(spec.design.members)
    done = trials * n_est
    rate = done / wall
    full = spec.trials * n_est / rate
    print(f"{args.tune.name}: {trials} trials x {n_est} estimators x {n_members} members = "
          f"{done * n_members} runs in {wall:.1f} s on {args.workers} workers "
          f"({args.executor}; load average {load:.1f} at the start)")
    print(f"{rate:.3f} trials/s, {done * n_members / wall:.2f} member runs/s; the file's "
          f"budget ({spec.trials} trials per estimator) extrapolates to {full:.0f} s "
          f"({full / 60:.1f} min) at this load")
    idle = cpu / args.workers * spec.trials / trials
    print(f"CPU time of the member runs {cpu:.1f} s ({cpu / (done * n_members):.2f} s per run): "
          f"on {args.workers} idle cores the file's budget takes about {idle:.0f} s "
          f"({idle / 60:.1f} min) plus the workers' start")


if __name__ == "__main__":
    main()
