"""The fault-diagnosis benchmark's cost: ``testbed benchmark`` from scratch, timed.

Runs the shipped benchmark (calibration of every estimator, then the 230 test members) in
a fresh folder on ``--workers`` workers and prints the wall time of each step, the CPU
time of the members (what two idle cores would need, divided by the workers) and the
machine's load before and after (the machine may be shared: say so beside the figure).

    python benchmarks/bench_diagnosis.py [--workers 2] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _cpu(folder: Path) -> float:
    """The members' CPU seconds recorded in a journal (``cpu_s`` of every row)."""
    path = folder / "rows.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return sum(r.get("cpu_s", 0.0) for r in rows)


def main() -> int:
    """Run the benchmark once and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--keep", type=Path, default=None, help="keep the outputs here")
    args = parser.parse_args()
    out = args.keep or Path(tempfile.mkdtemp(prefix="bench_diagnosis_"))
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "testbed", "benchmark", "--quiet",
                           "--workers", str(args.workers), "--out", str(out)], check=False)
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()
    if proc.returncode != 0:
        print(f"testbed benchmark exited {proc.returncode}", file=sys.stderr)
        return proc.returncode
    cal, test = _cpu(out / "calibration"), _cpu(out / "test")
    print(f"testbed benchmark, {args.workers} workers: wall {wall:.0f} s "
          f"({wall / 60:.1f} min); members' CPU: calibration {cal:.0f} s, test set {test:.0f} s"
          f" -> {(cal + test) / args.workers / 60:.1f} min on {args.workers} idle cores; "
          f"load average before {load0[0]:.1f}/{load0[1]:.1f}, after {load1[0]:.1f}/"
          f"{load1[1]:.1f} (1/5 min)")
    if args.keep is None:
        shutil.rmtree(out, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
