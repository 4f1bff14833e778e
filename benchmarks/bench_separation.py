"""Cost of methods ``separation`` and ``kalman_gains`` (a timing, not a test).

For the robot's model (``paper``'s Euler rules, q = 2, with and without the mean-value
vertices on pi/2) and for random models of the robot's size whose rules differ like the
robot's (``bench_synthesis.near_model(robot=True)``, q = 2 and 4), it prints the build
(affine maps and cvxpy problems), solve and total times of :func:`observer.synthesize`,
the number of solves kept (the first and each refinement) and whether the certificate was
verified.  Target: q = 2 under 2 s (build + compile + solve, on a 2-core machine).

Measured 2026-12-16, beta 0.95, best of 2, on the 2-core machine shared with two other
helpers' jobs (load average 2.5-3), total s:

    case       refine 0   refine 8 (solves kept)
    robot       0.43        2.44 (9)
    robot+mv    0.72       13.8 (9)
    near q=2    0.16       10.2 (2)
    near q=4    0.43        3.2 (1)
    kalman_gains: 0.02-0.08 s (the DARE, one LMI in P and the two cross-bound LMIs)

The first solve meets the 2 s target at q = 2; the default ``refine = 8`` does not. Since
the first measurement (refine 8: robot 12.3 s, robot+mv 33.2 s at load 8-12) the affine
map's build takes about half the time (the triangle indices made once per size, repeated
blocks found by hashing) and each refinement's minimum is solved first with the Clarabel
settings that succeed on it (robot: 28 solver calls to 20, the same points); what is left
is Clarabel's own time, about 20 solves of 0.05-0.45 s (more with the vertices). Clarabel's
Rust code panics on some refinements of ``near q=2`` (a backtrace on stderr); that try
counts as failed and the next settings are tried.

Run: ``python benchmarks/bench_separation.py [--refine 8] [--beta 0.95] [--repeats 1]``.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

from bench_synthesis import near_model

from observer import augmented_model, synthesize

TARGET_S = {2: 2.0}
WEIGHTS = {"cross": (1.0, 1.0), "fault_scale": (0.3, 0.05)}


def robot_cases() -> list[tuple[str, object, np.ndarray | None]]:
    """The robot's augmented model, without and with the vertices of pi/2."""
    from testbed.robot.certificates import mean_value_vertices
    from testbed.run.build import build
    from testbed.scenario import load_scenario

    aug = augmented_model(build(load_scenario("paper")).model)
    return [("robot", aug, None), ("robot+mv", aug, mean_value_vertices(aug, np.pi / 2))]


def time_one(aug, vertices, method: str, beta: float, refine: int, repeats: int) -> dict:
    """Best of ``repeats`` by total time."""
    best = None
    for _ in range(repeats):
        options = {**WEIGHTS, "refine": refine} if method == "separation" else {
            "process": np.diag([1e-6] * aug.r + [1e-2] * aug.n_f),
            "measurement": 1e-8 * np.eye(aug.p), "alpha": 0.95}
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = synthesize(aug, method, beta, vertices=vertices, options=options)
        row = {"wall": time.perf_counter() - start, "total": res.total_time_s,
               "build": res.build_time_s, "solve": res.solve_time_s,
               "feasible": res.feasible, "q": aug.q, "kept": res.findings[0][:60]}
        if best is None or row["total"] < best["total"]:
            best = row
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beta", type=float, default=0.95)
    parser.add_argument("--refine", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    cases = robot_cases() + [(f"near q={q}", augmented_model(near_model(0, q, robot=True)),
                              None) for q in (2, 4)]
    synthesize(cases[0][1], "decay", 0.9)  # warm-up: imports and first compile, not timed
    print(f"{'case':<10} {'method':<13} {'build s':>8} {'solve s':>8} {'total s':>8} "
          f"{'wall s':>7} feasible  target   solves kept")
    for name, aug, vertices in cases:
        for method in ("separation", "kalman_gains"):
            # kalman_gains is certified at 0.99 (its blend is slower than its rules)
            row = time_one(aug, vertices, method, args.beta if method == "separation"
                           else 0.99, args.refine, args.repeats)
            target = TARGET_S.get(row["q"])
            verdict = "-" if target is None or method != "separation" else (
                "met" if row["total"] <= target else "MISSED")
            print(f"{name:<10} {method:<13} {row['build']:>8.3f} {row['solve']:>8.3f} "
                  f"{row['total']:>8.3f} {row['wall']:>7.2f} {row['feasible']!s:<9} "
                  f"{verdict:<8} {row['kept']}", flush=True)


if __name__ == "__main__":
    main()
