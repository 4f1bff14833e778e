"""Solve: the problem of :mod:`observer.synthesis_build` with Clarabel, SCS if it raises
(the second stage of :func:`observer.synthesize`), and which SDP solvers are installed.

The attenuation families minimise ``kappa^2`` in one solve; where that point misses the
margin, one feasibility solve at a slightly larger bound gives a central point; where the
minimisation gives no point, ``kappa^2`` is bisected over feasibility problems and the
result says so.  A returned point is only a candidate: :meth:`LmiProblem.check
<observer.synthesis_build.LmiProblem.check>` verifies it.
"""

from __future__ import annotations

import importlib.util
import time
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from observer.exceptions import ArgumentTypeError, ParameterError, SynthesisError

if TYPE_CHECKING:
    from observer.synthesis_build import LmiProblem

__all__ = [
    "BISECTION_RATIO",
    "BISECTION_SOLVES",
    "GAMMA_SLACK",
    "KNOWN_STATUSES",
    "SDP_SOLVER_MODULES",
    "SolveOutcome",
    "returned_point",
    "run_solver",
    "sdp_solvers",
    "solve_problem",
    "solver_available",
    "validate_solver",
]

# cvxpy statuses under which a point is returned (cvxpy.settings.SOLUTION_PRESENT) and
# those that say infeasible / unbounded, inaccurate ones included.
SOLUTION_STATUSES = ("optimal", "optimal_inaccurate", "user_limit")
KNOWN_STATUSES = SOLUTION_STATUSES + (
    "infeasible",
    "infeasible_inaccurate",
    "unbounded",
    "unbounded_inaccurate",
    "infeasible_or_unbounded",
    "solver_error",
)

#: Where the minimum of ``kappa^2`` misses the margin, the feasibility problem is solved
#: with ``kappa^2 <= GAMMA_SLACK * kappa_min^2 + margin``: its central point has slack.
GAMMA_SLACK = 1.02


def run_solver(problem, solver: str, options: dict[str, Any] | None = None) -> bool:
    """Solve with ``solver`` (Clarabel with ``options``, retried with its defaults if those
    raise); False when it raised SolverError.  The solver's own console output is
    silenced (:mod:`observer.solver_output`)."""
    kwargs = {"canon_backend": "SCIPY"}
    from observer.solver_output import solver_output_silenced  # ctypes: only to solve

    with warnings.catch_warnings(), solver_output_silenced():
        # cvxpy warns "Solution may be inaccurate"; the status is reported and every
        # returned point is verified here, so the warning adds nothing.
        warnings.simplefilter("ignore", UserWarning)
        if options and solver == "CLARABEL":
            try:
                if _solve_inner(problem, solver, {**kwargs, **options}):
                    return True
            except (AttributeError, ValueError, TypeError):
                pass  # a setting this Clarabel build does not know: its defaults below
        return _solve_inner(problem, solver, kwargs)


def _solve_inner(problem, solver: str, kwargs: dict) -> bool:
    import cvxpy as cp

    try:
        if solver == "CLARABEL":
            problem.solve(solver=cp.CLARABEL, **kwargs)
        elif solver == "SCS":
            # A fallback after Clarabel raised, typically near infeasibility: bounded in
            # iterations and time, and its point is verified like any other.
            problem.solve(solver=cp.SCS, use_indirect=True, max_iters=2000, eps=1e-6,
                          time_limit_secs=20, **kwargs)
        else:
            problem.solve(solver=solver, **kwargs)
    except cp.error.SolverError:
        return False
    return True


def _solve_with_fallback(problem, name: str, solver: str,
                         options: dict[str, Any] | None = None) -> str:
    """Solve; on a raise retry with SCS.  The solver used."""
    if run_solver(problem, solver, options):
        return solver
    if solver != "SCS" and run_solver(problem, "SCS"):
        return "SCS"
    raise SynthesisError(f"{name}: every solver raised an error ({solver}, SCS)")


@dataclass
class SolveOutcome:
    """The point a solve returned (None: no point), its status and the solver used."""

    x: np.ndarray | None
    status: str
    solver: str
    compile_time_s: float
    solve_time_s: float
    note: str | None = None


def returned_point(lp: LmiProblem, problem) -> np.ndarray | None:
    if problem.status not in SOLUTION_STATUSES or lp.x.value is None:
        return None
    return np.asarray(lp.x.value, dtype=float).copy()


#: Bisection on ``kappa^2`` when the one-shot minimisation gave no point: stop when the
#: bracket is within this ratio (1.21 on kappa^2 is 10 % on kappa), at most this many solves.
BISECTION_RATIO, BISECTION_SOLVES = 1.21, 14


def _solve_attenuation(lp: LmiProblem, solver: str
                       ) -> tuple[np.ndarray | None, str, str, str | None]:
    """Minimise ``kappa^2`` once; where that point misses the margin, one feasibility solve
    at a slightly larger ``kappa^2``; where the minimisation gave no point at all (Clarabel
    raises near the boundary), a bisection on ``kappa^2`` over feasibility problems, said
    in the returned note, so a bound is never reported as a minimum.

    Returns ``(point, status of the solve that gave it, solver used, note)``."""
    x = returned_point(lp, lp.problem) if run_solver(lp.problem, solver, lp.solver_options) \
        else None
    if x is not None and lp.check(x).blocks_hold:
        return x, str(lp.problem.status), solver, None
    if x is not None:
        gamma = float(lp.values(x)[lp.family.attenuation][0, 0])
        lp.kappa_bound.value = max(GAMMA_SLACK * gamma, 0.0) + lp.margin
        used = _solve_with_fallback(lp.feasibility, lp.family.name, solver, lp.solver_options)
        return returned_point(lp, lp.feasibility), str(lp.feasibility.status), used, None
    return _bisect_attenuation(lp, solver)


def _feasible_at(lp: LmiProblem, solver: str, gamma: float
                 ) -> tuple[np.ndarray | None, str, str]:
    """A verified point with ``kappa^2 <= gamma`` (None: none found), the solver used and
    the solve's status."""
    lp.kappa_bound.value = gamma
    used = _solve_with_fallback(lp.feasibility, lp.family.name, solver, lp.solver_options)
    x = returned_point(lp, lp.feasibility)
    return (x if x is not None and lp.check(x).blocks_hold else None), used, \
        str(lp.feasibility.status)


def _bisect_attenuation(lp: LmiProblem, solver: str
                        ) -> tuple[np.ndarray | None, str, str, str | None]:
    """The smallest ``kappa^2`` within :data:`BISECTION_RATIO` by geometric bisection."""
    hi = float(lp.kappa_bound.value)
    x, used, status = _feasible_at(lp, solver, hi)
    if x is None:
        return None, status, used, None
    hi = float(lp.values(x)[lp.family.attenuation][0, 0]) + lp.margin
    lo, n = 0.0, 1
    while n < BISECTION_SOLVES and (lo == 0.0 or hi / lo > BISECTION_RATIO):
        mid = hi / 100.0 if lo == 0.0 else float(np.sqrt(lo * hi))
        y, solved_by, solved = _feasible_at(lp, solver, mid)
        n += 1
        if y is None:
            lo = mid
        else:
            x, used, status = y, solved_by, solved
            hi = float(lp.values(y)[lp.family.attenuation][0, 0]) + lp.margin
    below = (f"no certified point was found at kappa = {np.sqrt(lo):.4g} (the reported "
             f"kappa is within {100 * (np.sqrt(hi / lo) - 1):.0f} % of it)" if lo
             else "the bisection found no lower end")
    note = (f"the one-shot minimisation of kappa^2 returned no point, so kappa^2 was "
            f"bisected over {n} feasibility solves: {below}")
    return x, status, used, note


def _compile_time(*problems) -> float:
    return float(sum(getattr(p, "compilation_time", None) or 0.0
                     for p in problems if p is not None and p.status is not None))


def solve_problem(lp: LmiProblem, solver: str) -> SolveOutcome:
    """One solve (with fallback); see :func:`_solve_attenuation` for the kappa families."""
    t1 = time.perf_counter()
    note = None
    if lp.family.attenuation:
        x, status, used, note = _solve_attenuation(lp, solver)
    else:
        used = _solve_with_fallback(lp.problem, lp.family.name, solver, lp.solver_options)
        x, status = returned_point(lp, lp.problem), str(lp.problem.status)
    compile_time = _compile_time(lp.problem, lp.feasibility)
    elapsed = time.perf_counter() - t1
    return SolveOutcome(x, status, used, compile_time,
                        max(elapsed - compile_time, 0.0), note)


def sdp_solvers() -> tuple[str, ...]:
    """The installed cvxpy solvers that accept semidefinite constraints (imports cvxpy)."""
    from cvxpy.constraints import PSD, SvecPSD
    from cvxpy.reductions.solvers.defines import INSTALLED_SOLVERS, SOLVER_MAP_CONIC

    return tuple(name for name in INSTALLED_SOLVERS if name in SOLVER_MAP_CONIC and (
        {PSD, SvecPSD} & set(SOLVER_MAP_CONIC[name].SUPPORTED_CONSTRAINTS)))


#: cvxpy's solvers of semidefinite programs and the module each needs: their availability
#: is found without importing cvxpy (whose ``import`` loads its whole atom library and
#: scipy.stats, 1-4 s); any other name is checked against :func:`sdp_solvers`.
SDP_SOLVER_MODULES = {"CLARABEL": "clarabel", "SCS": "scs", "MOSEK": "mosek",
                      "CVXOPT": "cvxopt", "COPT": "coptpy", "SDPA": "sdpap"}


def solver_available(name: str) -> bool:
    """``name`` (upper case) is an installed cvxpy solver of semidefinite programs; for
    the solvers of :data:`SDP_SOLVER_MODULES` by finding cvxpy's and the solver's modules
    (nothing imported)."""
    module = SDP_SOLVER_MODULES.get(name)
    if module is None:
        return name in sdp_solvers()
    return all(importlib.util.find_spec(m) is not None for m in ("cvxpy", module))


def validate_solver(solver) -> str:
    """``solver`` upper-cased, refused unless an installed SDP solver (no silent SCS)."""
    if not isinstance(solver, str):
        raise ArgumentTypeError(f"solver: expected a cvxpy solver name, got "
                                f"{type(solver).__name__} {solver!r:.40}")
    if not solver_available(solver.upper()):
        raise ParameterError(f"solver: {solver!r:.40} is not an installed cvxpy solver of "
                             f"semidefinite programs; choose from {', '.join(sdp_solvers())}")
    return solver.upper()

