"""Cost of the LMI synthesis against the number of rules (a timing, not a test).

Random models of the robot's size (r = 4 differential and 2 algebraic variables, one
input, three outputs, one actuator and one sensor fault: n1 = 6) with q = 2, 4, 8 rules,
for each method of :func:`observer.synthesize`.  For every run it prints the build
(construction of the affine map and of the cvxpy problem), compile (cvxpy's
canonicalisation) and solve times apart, the number and size of the LMI blocks, the
solver status and whether the certificate was verified.

Targets (per synthesis, build + compile + solve, on a 2-core machine): q = 2 under
0.5 s, q = 8 under 10 s.  For ``l2`` the solve time includes the bisection on kappa
(up to 10 further solves of the same compiled problem).

Two families of models: ``--family near`` (default) takes one random model and lets its
rules differ only in ``A21``, as the robot's rules differ only in the gravity entry, so
decay and l2 are feasible and the timings are those of finding a certificate;
``--family independent`` draws every rule on its own (``random_model``): the rules are
far apart, decay and l2 are then mostly infeasible and the timings are those of proving
infeasibility.  ``--relaxation tanaka-wang`` times the relaxed problems.

Run: ``python benchmarks/bench_synthesis.py [--beta 0.95] [--relaxation none]
[--rules 2 4 8] [--methods paper decay l2] [--repeats 1] [--seed 0]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import numpy as np
from model_factory import random_model

from observer import DescriptorTSModel, augmented_model, synthesize

RULES = (2, 4, 8)
METHODS = ("paper", "decay", "l2")
TARGETS_S = {2: 0.5, 8: 10.0}
ROBOT_SIZE = {"r": 4, "n_alg": 2, "m": 1, "p": 3, "n_a": 1, "n_s": 1}


def near_model(seed: int, q: int, spread: float = 0.05):
    """Robot-like rules: one random model whose rules differ only in ``A21``.

    As in the robot (whose two rules differ in the gravity entry of an algebraic row),
    ``A12``, ``A22``, ``C2`` are shared, so the rules are close and the decay LMI is
    feasible: the timings are then those of finding and verifying a certificate.
    """
    base = random_model(seed, q=1, **ROBOT_SIZE)
    rng = np.random.default_rng(seed + 1000)
    r = base.r
    A = np.repeat(base.A, q, axis=0)
    A[:, r:, :r] += spread * rng.normal(size=(q, base.n - r, r))
    return DescriptorTSModel.from_matrices(base.E, A, base.B[0], base.C[0], Fa=base.Fa[0],
                                           Fs=base.Fs[0])


def bench(q: int, method: str, beta: float, seed: int, repeats: int, relaxation: str,
          family: str = "near") -> dict:
    """Best of ``repeats`` (by total time) for one model size and method."""
    model = near_model(seed, q) if family == "near" else random_model(seed, q=q, **ROBOT_SIZE)
    aug = augmented_model(model)
    best = None
    for _ in range(repeats):
        start = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # cvxpy's "may be inaccurate" notes
            res = synthesize(aug, method, beta, relaxation=relaxation)
        wall = time.perf_counter() - start
        row = {
            "q": q,
            "method": method,
            "build": res.build_time_s,
            "compile": res.compile_time_s,
            "solve": res.solve_time_s,
            "total": res.total_time_s,
            "wall": wall,
            "blocks": res.n_blocks,
            "size": res.block_size,
            "vars": res.n_variables,
            "status": res.status,
            "feasible": res.feasible,
            "solver": res.solver,
        }
        if best is None or row["total"] < best["total"]:
            best = row
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--beta", type=float, default=0.95, help="decay rate (default 0.95)")
    parser.add_argument("--repeats", type=int, default=1, help="runs per case (best kept)")
    parser.add_argument("--seed", type=int, default=0, help="seed of random_model")
    parser.add_argument("--relaxation", choices=("none", "tanaka-wang"), default="none")
    parser.add_argument("--rules", type=int, nargs="+", default=list(RULES))
    parser.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS))
    parser.add_argument("--family", choices=("near", "independent"), default="near",
                        help="near: robot-like rules differing in A21 (default); "
                        "independent: every rule drawn on its own (mostly infeasible)")
    args = parser.parse_args()

    # Warm-up: the first synthesis imports cvxpy and the solvers (about 1 s); not timed.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        synthesize(augmented_model(random_model(0, q=1, r=1, n_alg=1, p=1, n_a=0)), "decay")

    print(f"synthesis timing: models {args.family}, beta = {args.beta:g}, "
          f"relaxation = {args.relaxation}, "
          f"seed = {args.seed}, repeats = {args.repeats}, cpus = {os.cpu_count()}")
    header = (f"{'q':>2} {'method':<6} {'build s':>8} {'compile s':>9} {'solve s':>8} "
              f"{'total s':>8} {'wall s':>7} {'blocks':>6} {'size':>4} {'vars':>5} "
              f"{'status':<22} {'feasible':<8} {'solver':<8} target")
    print(header)
    print("-" * len(header))
    rows = []
    for q in args.rules:
        for method in args.methods:
            row = bench(q, method, args.beta, args.seed, args.repeats, args.relaxation,
                        args.family)
            target = TARGETS_S.get(q)
            if target is None:
                verdict = "-"
            else:
                met = row["total"] <= target
                verdict = f"{'met' if met else 'MISSED'} (< {target:g} s)"
            row["verdict"] = verdict
            rows.append(row)
            print(f"{q:>2} {method:<6} {row['build']:>8.3f} {row['compile']:>9.3f} "
                  f"{row['solve']:>8.3f} {row['total']:>8.3f} {row['wall']:>7.3f} "
                  f"{row['blocks']:>6} {row['size']:>4} {row['vars']:>5} "
                  f"{row['status']:<22} {row['feasible']!s:<8} {row['solver']:<8} "
                  f"{verdict}", flush=True)
    missed = [r for r in rows if r["verdict"].startswith("MISSED")]
    print()
    if missed:
        print("targets missed: " + ", ".join(
            f"q = {r['q']} {r['method']} ({r['total']:.2f} s)" for r in missed))
    else:
        print("every target met")


if __name__ == "__main__":
    main()
