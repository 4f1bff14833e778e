"""One semidefinite program from an LMI family's numpy blocks, for the methods that run their
own sequence of solves (``separation``, ``kalman_gains``): the blocks' affine map
(:func:`observer.lmi.core.affine_map`), a linear objective, floors on the Lyapunov
matrices, and Clarabel with the settings that survive ill-conditioned problems.

Clarabel stops with "NumericalError" on some well-posed problems of this project (a
strictly feasible LMI whose gains make a row of the error matrix vanish: its feasible set
is unbounded in that direction), and solves them with equilibration switched off or a
larger static regularisation; :data:`CLARABEL_RETRIES` are tried in turn, then SCS (a
panic of Clarabel's Rust code counts as a raise).  As everywhere, the point is verified by
the caller, never trusted.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from observer.exceptions import SynthesisError
from observer.lmi.core import Var, affine_map, unpack
from observer.solver_output import solver_output_silenced

__all__ = ["CLARABEL_RETRIES", "REPEAT_TOL", "SdpOutcome", "solve_lmi"]

#: Clarabel settings tried in turn when the previous one raised (cvxpy keyword arguments).
CLARABEL_RETRIES: tuple[dict, ...] = ({}, {"equilibrate_enable": False},
                                      {"static_regularization_constant": 1e-7})


@dataclass
class SdpOutcome:
    """The decision matrices at the returned point (None: none), status, solver, times."""

    values: dict[str, np.ndarray] | None
    status: str
    solver: str
    build_time_s: float
    solve_time_s: float
    n_variables: int
    shape: tuple[int, ...]


def _linear(fn: Callable[[dict], float], variables: list[Var]) -> np.ndarray:
    """``c`` with ``fn(values) = c x + fn(0)`` (``fn`` affine), by the basis vectors."""
    nx = sum(v.size for v in variables)
    base = float(fn(unpack(variables, np.zeros(nx))))
    return np.array([float(fn(unpack(variables, np.eye(1, nx, k)[0]))) - base
                     for k in range(nx)])


#: Blocks whose affine maps agree to this relative precision count as repeats.
REPEAT_TOL = 1e-12


def _distinct_blocks(F, g: np.ndarray, shape: tuple[int, ...]):
    """Drop the blocks that repeat another one (same affine map to :data:`REPEAT_TOL`,
    e.g. a mean-value vertex ``Qt(cos(pi/2))`` and the rule ``Qt_1``): the constraint set
    is unchanged up to that precision (the caller verifies on the full set anyway), and
    Clarabel fails on repeated cones."""
    K, s, _ = shape
    rows = s * s
    Fd = F.toarray().reshape(K, rows * F.shape[1])
    key = np.concatenate([Fd, g.reshape(K, rows)], axis=1)
    key = np.round(key / max(float(np.abs(key).max()), 1e-300), int(-np.log10(REPEAT_TOL)))
    _, first = np.unique(key, axis=0, return_index=True)
    keep = np.sort(first)
    if keep.size == K:
        return F, g, shape
    idx = (keep[:, None] * rows + np.arange(rows)).ravel()
    return F[idx], g[idx], (keep.size, s, s)


def _problem(blocks: Callable[[dict], np.ndarray], variables: list[Var],
             objective: Callable[[dict], float] | None, floors: Mapping[str, float],
             margin: float, bound: float | None):
    import cvxpy as cp

    F, g, shape = _distinct_blocks(*affine_map(blocks, variables))
    K, s, _ = shape
    x = cp.Variable(F.shape[1])
    cons = [cp.PSD(-cp.reshape(F @ x + g, (K, s, s), order="C")
                   - margin * np.broadcast_to(np.eye(s), (K, s, s)))]
    for name, floor in floors.items():
        Fl, gl, (n, _) = affine_map(lambda v, name=name: v[name], variables)
        cons.append(cp.reshape(Fl @ x + gl, (n, n), order="C") >> floor * np.eye(n))
    goal = 0 if objective is None else _linear(objective, variables) @ x
    if bound is not None and objective is not None:  # a central point below the bound
        cons.append(goal + float(objective(unpack(variables, np.zeros(x.size)))) <= bound)
        goal = 0
    return cp.Problem(cp.Minimize(goal), cons), x, shape


def _is_panic(exc: BaseException) -> bool:
    """A Rust panic surfaced by pyo3 (``pyo3_runtime.PanicException``, a ``BaseException``:
    Clarabel's eigenvalue step can fail on an ill-conditioned cone); treated as the solver
    raising."""
    return type(exc).__name__ == "PanicException"


def _solve(problem, solver: str) -> str:
    """Solve with ``solver`` (Clarabel: each of :data:`CLARABEL_RETRIES`), then SCS."""
    import cvxpy as cp

    tries = [(solver, o) for o in (CLARABEL_RETRIES if solver == "CLARABEL" else ({},))]
    tries.append(("SCS", {"use_indirect": True, "max_iters": 5000, "eps": 1e-7}))
    for name, options in tries:
        try:
            with warnings.catch_warnings(), solver_output_silenced():
                warnings.simplefilter("ignore", UserWarning)  # "may be inaccurate"
                problem.solve(solver=name, canon_backend="SCIPY", **options)
            return name
        except cp.error.SolverError:
            continue
        except BaseException as exc:  # Clarabel's Rust code may panic on a bad cone
            if not _is_panic(exc):
                raise
            continue
    raise SynthesisError(f"every solver raised an error ({solver}, SCS)")


def solve_lmi(blocks: Callable[[dict], np.ndarray], variables: list[Var], *,
              objective: Callable[[dict], float] | None = None,
              floors: Mapping[str, float] | None = None, margin: float = 1e-4,
              solver: str = "CLARABEL", bound: float | None = None) -> SdpOutcome:
    """Minimise ``objective`` subject to ``blocks(values) <= -margin I`` and
    ``values[name] >= floor I`` for each Lyapunov matrix named in ``floors``; with
    ``bound``, find a point with ``objective <= bound`` instead (no objective: the
    interior-point answer is central, so it has slack where the minimum has none).

    ``blocks`` and ``objective`` must be affine in the decision matrices (numpy functions
    of ``values``, as every family's blocks).  Returns the point (not verified).
    """
    t0 = time.perf_counter()
    problem, x, shape = _problem(blocks, variables, objective, floors or {}, margin, bound)
    t1 = time.perf_counter()
    used = _solve(problem, solver)
    ok = problem.status in ("optimal", "optimal_inaccurate") and x.value is not None
    values = unpack(variables, np.asarray(x.value, dtype=float)) if ok else None
    return SdpOutcome(values, str(problem.status), used, t1 - t0, time.perf_counter() - t1,
                      int(x.size), tuple(shape))
