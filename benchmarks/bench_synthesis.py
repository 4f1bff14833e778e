"""Cost of the LMI synthesis against the number of rules (a timing, not a test).

Random models of the robot's size (r = 4 differential and 2 algebraic variables, one
input, three outputs, one actuator and one sensor fault: n1 = 6) with q = 2, 4, 8 rules,
for each method of :func:`observer.synthesize`.  For every run it prints the build
(construction of the affine map and of the cvxpy problem), compile (cvxpy's
canonicalisation) and solve times apart, the number and size of the LMI blocks, the
solver status and whether the certificate was verified.

Targets (per synthesis, build + compile + solve, on a 2-core machine): q = 2 under
0.5 s, q = 8 under 10 s.  "cpu s" is the process's CPU time of the call, which a loaded
machine inflates much less than the wall time.  ``l2`` and ``noise`` minimise kappa^2 in
one solve (plus one feasibility solve where that point misses the margin).

Three families of models (``--family``, several allowed; default ``robot near``):
``robot`` takes one random model and lets its rules differ only in one column of
``A21`` with ``C2 = 0``, as the robot's rules differ only in the gravity entry: ``Tt``
and ``U`` are common, so the ``(i, j, h)`` blocks collapse to ``(i, j)``.  ``near``
lets the rules differ in all of ``A21`` with ``C2 != 0``: ``Tt`` differs between rules
and nothing collapses (the hard case of issue 9).  Both keep the rules close, so decay
and l2 are feasible and the timings are those of finding a certificate.
``independent`` draws every rule on its own (``random_model``): decay and l2 are then
mostly infeasible and the timings are those of proving infeasibility.
``--relaxation tanaka-wang`` times the relaxed problems.

Measured 2026-12-14 (2 cores shared with five other jobs, so contended; beta 0.95, total
build + compile + solve in s; before issue 9 l2 took 1.3 s at q = 2 and 170-230 s at q = 8
with an eight-solve bisection on kappa, paper 30-40 s at q = 8):

    family q   paper  decay  l2     meanvalue robust lipschitz noise
    robot  2   0.000  0.02   0.06   0.02      0.16   0.04      0.12
    robot  8   0.002  0.59   1.38   0.23      1.97   1.01      1.82
    near   2   0.000  0.05   0.28   0.03      0.21   -         0.26
    near   8   0.002  0.97   38.4   2.26      36.5   -         2.46

Before issue 16, ``near`` q = 8 l2 and robust missed the 10 s target: 512 blocks of size
16-18 on 166 variables, about 42 Clarabel iterations at 0.45-0.9 s each.  Since then
their blocks reach the solver through the exact lift of :mod:`observer.lmi.lift` (64
cones of size 12-14 and 512 of size 10) and Clarabel's ``faer`` factorisation; the point
is still verified on all 512 original blocks.  Measured 2026-12-16, 2 cores at load
11-15 (other jobs), so the wall times are inflated about 4x; "cpu s" is this process's
CPU time, the figure to compare (before -> after, total wall s / cpu s):

    family q   method  before           after
    near   8   l2      110.4 / 25.7     47.8 / 10.3
    near   8   robust  151.5 / 30.6     46.5 / 10.4
    robot  8   l2      10.9 / 2.38      2.49 / 0.52
    robot  8   robust  10.4 / 2.28      2.10 / 0.49

Measured again 2026-12-16 in the evening at load 3.3-3.9 (``--rules 8 --methods l2
robust --family near``, total wall / cpu s): l2 8.02 / 7.89, robust 9.57 / 9.18 (the
10 s target met at this load, robust not by much).

The kappa agree within 0.1 % (l2 0.2369 -> 0.2367, robust 0.7288 -> 0.7287: the same
optimum to the solver's tolerance).  Other things tried and measured on the full
problem: looser Clarabel tolerances (fewer iterations, kappa 0.1-0.3 % off), ``faer``
alone (1.1-1.2x), no chordal decomposition (slower), cvxopt (wrongly "infeasible"),
constraint generation on the violated blocks (2.5x fewer block-iterations for l2, 1.4x
for robust; no gain once lifted, whose common part dominates).

Run: ``python benchmarks/bench_synthesis.py [--beta 0.95] [--relaxation none]
[--rules 2 4 8] [--methods paper decay l2 lipschitz noise] [--family robot near]
[--repeats 1] [--seed 0]``.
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
METHODS = ("paper", "decay", "l2", "meanvalue", "robust", "lipschitz", "noise")
FAMILIES = ("robot", "near", "independent")
#: ell for ``lipschitz`` (a small constant, so the problem is feasible on these models)
LIPSCHITZ_CONSTANT = 1e-3
TARGETS_S = {2: 0.5, 8: 10.0}
ROBOT_SIZE = {"r": 4, "n_alg": 2, "m": 1, "p": 3, "n_a": 1, "n_s": 1}


def near_model(seed: int, q: int, spread: float = 0.05, *, robot: bool = False):
    """Close rules: one random model whose rules differ only in ``A21``.

    ``A12``, ``A22``, ``C2`` are shared, so the rules are close and the decay LMI is
    feasible.  ``robot=True``: as in the robot (whose two rules differ in the gravity
    entry of an algebraic row on the link angle), only one column of ``A21`` differs and
    ``C2 = 0``, so ``Tt`` and ``U`` are common to all rules.
    """
    base = random_model(seed, q=1, **ROBOT_SIZE)
    rng = np.random.default_rng(seed + 1000)
    r = base.r
    A = np.repeat(base.A, q, axis=0)
    C = base.C[0].copy()
    if robot:
        A[:, r:, 1] += spread * rng.normal(size=(q, base.n - r))
        C[:, r:] = 0.0
    else:
        A[:, r:, :r] += spread * rng.normal(size=(q, base.n - r, r))
    return DescriptorTSModel.from_matrices(base.E, A, base.B[0], C, Fa=base.Fa[0],
                                           Fs=base.Fs[0])


def bench_model(family: str, seed: int, q: int, spread: float = 0.05) -> DescriptorTSModel:
    """The model of one benchmark family (see the module docstring)."""
    if family == "independent":
        return random_model(seed, q=q, **ROBOT_SIZE)
    return near_model(seed, q, spread, robot=family == "robot")


def method_data(method: str, family: str, seed: int, q: int, aug) -> dict:
    """The extra arguments of ``method``: meanvalue takes the rules as its vertices, robust
    a plant whose rules differ by a 6 % spread instead of 5 % (q plant matrices)."""
    if method == "meanvalue":
        return {"vertices": aug.Qt}
    if method == "robust":
        plant = augmented_model(bench_model(family, seed, q, spread=0.06))
        return {"plant": {k: getattr(plant, k) for k in ("Qt", "Rt", "Tt", "U")}}
    return {}


def bench(q: int, method: str, beta: float, seed: int, repeats: int, relaxation: str,
          family: str = "near") -> dict:
    """Best of ``repeats`` (by total time) for one model size and method."""
    aug = augmented_model(bench_model(family, seed, q))
    ell = LIPSCHITZ_CONSTANT if method == "lipschitz" else None
    if method == "lipschitz" and family != "robot":
        return None  # lipschitz needs Tt and U common to all rules
    best = None
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # cvxpy's "may be inaccurate" notes
            res = synthesize(aug, method, beta, relaxation=relaxation,
                             lipschitz_constant=ell,
                             **method_data(method, family, seed, q, aug))
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        row = {
            "q": q,
            "family": family,
            "method": method,
            "kappa": res.kappa,
            "build": res.build_time_s,
            "compile": res.compile_time_s,
            "solve": res.solve_time_s,
            "total": res.total_time_s,
            "wall": wall,
            "cpu": cpu,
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
    parser.add_argument("--family", choices=FAMILIES, nargs="+", default=["robot", "near"],
                        help="robot: Tt common (collapses); near: Tt differs between rules; "
                        "independent: every rule drawn on its own (mostly infeasible)")
    args = parser.parse_args()

    # Warm-up: the first synthesis imports cvxpy and the solvers (about 1 s); not timed.
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        synthesize(augmented_model(random_model(0, q=1, r=1, n_alg=1, p=1, n_a=0)), "decay")

    print(f"synthesis timing: families {' '.join(args.family)}, beta = {args.beta:g}, "
          f"relaxation = {args.relaxation}, "
          f"seed = {args.seed}, repeats = {args.repeats}, cpus = {os.cpu_count()}")
    header = (f"{'family':<11} {'q':>2} {'method':<9} {'build s':>8} {'compile s':>9} "
              f"{'solve s':>8} {'total s':>8} {'cpu s':>7} {'blocks':>6} {'size':>4} {'vars':>5} "
              f"{'kappa':>9} {'status':<18} {'feasible':<8} {'solver':<8} target")
    print(header)
    print("-" * len(header))
    rows = []
    for family in args.family:
        for q in args.rules:
            for method in args.methods:
                row = bench(q, method, args.beta, args.seed, args.repeats, args.relaxation,
                            family)
                if row is not None:
                    rows.append(_print_row(row))
    missed = [r for r in rows if r["verdict"].startswith("MISSED")]
    print()
    if missed:
        print("targets missed: " + ", ".join(
            f"{r['family']} q = {r['q']} {r['method']} ({r['total']:.2f} s)" for r in missed))
    else:
        print("every target met")


def _print_row(row: dict) -> dict:
    target = TARGETS_S.get(row["q"])
    if target is None:
        row["verdict"] = "-"
    else:
        row["verdict"] = f"{'met' if row['total'] <= target else 'MISSED'} (< {target:g} s)"
    kappa = "-" if row["kappa"] is None else f"{row['kappa']:.4g}"
    print(f"{row['family']:<11} {row['q']:>2} {row['method']:<9} {row['build']:>8.3f} "
          f"{row['compile']:>9.3f} {row['solve']:>8.3f} {row['total']:>8.3f} {row['cpu']:>7.2f} "
          f"{row['blocks']:>6} {row['size']:>4} {row['vars']:>5} {kappa:>9} "
          f"{row['status']:<18} {row['feasible']!s:<8} {row['solver']:<8} {row['verdict']}",
          flush=True)
    return row


if __name__ == "__main__":
    main()
