"""LMI synthesis of the observer gains ``W_j`` of eq. (17), with self-checked certificates.

Seven methods (``method=``, :data:`observer.vocabulary.METHODS`), each an LMI family of
:mod:`observer.lmi` (its module docstring states the blocks):

``"paper"``
    Theorem (31) of the paper, for every ``(i, j, h)``.  It cannot be satisfied for any
    model with an input or a fault (``docs/method.md`` section 6); the result
    says why, computed from the matrices.
``"decay"``
    A common ``P > 0`` and ``L_j`` for all ``(j, h)``: exact decay rate ``b`` of the error
    when the premise is known (docs/method.md section 7).
``"lipschitz"``
    The premise mismatch as Lipschitz in the error on a stated region (S-procedure).
``"noise"``
    Decay rate ``b`` plus the smallest l2 gain ``kappa`` from measurement noise to the
    fault-estimation error (bounded-real lemma).
``"l2"``
    The decay LMI plus the premise-mismatch term ``w = [X1; u]`` as a disturbance, with
    minimal attenuation ``kappa``.
``"meanvalue"``
    The unmeasured premise through the differential mean value theorem: one ``P`` for
    every vertex ``Qt(s_v)`` (stated by the caller) and every rule gain; decay rate ``b``
    of the error with weights from the estimate while the trajectory stays in the
    region the vertices cover (docs/method.md section 9).
``"robust"``
    The plant is not the model: the smallest l2 gain ``kappa`` from the model error
    ``[X1; u (; residual)]`` over stated plant matrices to the fault-estimation error;
    for constant signals the fault-estimate bias is at most ``kappa |w|``.

:func:`synthesize` is a pipeline: build (the family's affine map and one cvxpy problem)
-> solve (Clarabel, SCS if it raises) -> verify (:func:`observer.certificate.check_point`:
every block assembled at the returned point against the margin; a point that violates it
is infeasible whatever the solver's status said) -> explain (:mod:`observer.diagnosis`).
Every LMI is homogeneous, so the Lyapunov matrices are normalised (``>= I``) and each
block is asked to be ``<= -margin I``.
"""

from __future__ import annotations

import importlib.util
import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from observer.certificate import check_point
from observer.decomposition import AugmentedModel
from observer.diagnosis import (
    common_lyapunov_sentence,
    detectability_findings,
    paper_obstructions,
    psi_spectral_radii,
)
from observer.exceptions import ArgumentTypeError, ParameterError, SynthesisError
from observer.lmi import DRIVERS, family, lmi_blocks
from observer.lmi.arguments import FamilyArguments, family_arguments
from observer.lmi.core import (
    BlockIndex,
    LmiFamily,
    Var,
    affine_map,
    assemble,
    index_grid,
    outputs_common,
    unpack,
)
from observer.validation import positive_number
from observer.vocabulary import METHODS, Method, Relaxation

if TYPE_CHECKING:
    from observer.lmi.lift import Lift

__all__ = [
    "METHODS",
    "SynthesisResult",
    "lmi_blocks",
    "psi_spectral_radii",
    "sdp_solvers",
    "solver_available",
    "synthesize",
]

# cvxpy statuses under which a point is returned (cvxpy.settings.SOLUTION_PRESENT) and
# those that say infeasible / unbounded, inaccurate ones included.
_SOLUTION_STATUSES = ("optimal", "optimal_inaccurate", "user_limit")
_KNOWN_STATUSES = _SOLUTION_STATUSES + (
    "infeasible",
    "infeasible_inaccurate",
    "unbounded",
    "unbounded_inaccurate",
    "infeasible_or_unbounded",
    "solver_error",
)


@dataclass
class SynthesisResult:
    """Outcome of :func:`synthesize`; :meth:`to_dict` is JSON-serialisable.

    Attributes
    ----------
    method, beta, margin, relaxation : the problem asked.
    feasible : bool
        True only when the verified point satisfies every block with the margin and the
        Lyapunov matrices are positive definite.
    status : str
        cvxpy's status string (e.g. ``"optimal"``, ``"infeasible_inaccurate"``).
    solver : str
        Solver actually used (``"CLARABEL"``, or ``"SCS"`` after a fallback).
    reason : str or None
        Why the problem is infeasible, computed from the matrices.
    gains : ndarray (q, n1, p) or None
        ``W_j = P^-1 L_j`` (eq. 33).
    lyapunov : dict of ndarray
        ``P`` (decay, l2) or ``Y1, Y2`` (paper).
    achieved_decay : float or None
        ``max_jh rho(Qt_j - W_j Tt_h)`` (eq. 28).
    psi_radii : ndarray (q, q) or None
    max_block_eigenvalue : float or None
        Largest eigenvalue over all assembled blocks at the returned point.
    worst_block : list of int or None
        Rule indices (i, j, h), 1-based, of that block.
    condition_number : float or None
        Of ``P`` (or ``Y1``).
    kappa : float or None
        ``l2``: attenuation of the premise mismatch, and ``ultimate_bound_gain =
        kappa / sqrt((1 - beta^2) lambda_min(P))`` bounds
        ``limsup |gamma1| <= ultimate_bound_gain * sup |[X1; u]|``.  ``noise``: the l2 gain
        from sensor noise to the fault-estimation error.
    lipschitz_constant : float or None
        ``lipschitz``: the ``ell`` the certificate was computed for.
    findings : list of str
        Facts computed from the matrices (spectral radii, PSD blocks, detectability).
    """

    method: str
    beta: float
    margin: float
    relaxation: str
    feasible: bool
    status: str
    solver: str
    reason: str | None = None
    gains: np.ndarray | None = None
    lyapunov: dict[str, np.ndarray] = field(default_factory=dict)
    achieved_decay: float | None = None
    psi_radii: np.ndarray | None = None
    max_block_eigenvalue: float | None = None
    worst_block: list[int] | None = None
    condition_number: float | None = None
    kappa: float | None = None
    ultimate_bound_gain: float | None = None
    lipschitz_constant: float | None = None
    n_blocks: int = 0
    block_size: int = 0
    n_variables: int = 0
    build_time_s: float = 0.0
    compile_time_s: float = 0.0
    solve_time_s: float = 0.0
    findings: list[str] = field(default_factory=list)

    @property
    def total_time_s(self) -> float:
        """Construction + compilation + solve."""
        return self.build_time_s + self.compile_time_s + self.solve_time_s

    def to_dict(self) -> dict:
        """Plain Python types only (lists, floats, str, None)."""

        def conv(x):
            if isinstance(x, np.ndarray):
                return x.tolist()
            if isinstance(x, (np.floating, np.integer)):
                return x.item()
            return x

        return {
            "method": self.method,
            "beta": self.beta,
            "margin": self.margin,
            "relaxation": self.relaxation,
            "feasible": bool(self.feasible),
            "status": self.status,
            "solver": self.solver,
            "reason": self.reason,
            "gains": conv(self.gains),
            "lyapunov": {k: conv(v) for k, v in self.lyapunov.items()},
            "achieved_decay": conv(self.achieved_decay),
            "psi_radii": conv(self.psi_radii),
            "max_block_eigenvalue": conv(self.max_block_eigenvalue),
            "worst_block": self.worst_block,
            "condition_number": conv(self.condition_number),
            "kappa": conv(self.kappa),
            "ultimate_bound_gain": conv(self.ultimate_bound_gain),
            "lipschitz_constant": conv(self.lipschitz_constant),
            "n_blocks": self.n_blocks,
            "block_size": self.block_size,
            "n_variables": self.n_variables,
            "build_time_s": self.build_time_s,
            "compile_time_s": self.compile_time_s,
            "solve_time_s": self.solve_time_s,
            "findings": list(self.findings),
        }


# ------------------------------------------------------------------------------- build
#: Where the minimum of ``kappa^2`` misses the margin, the feasibility problem is solved
#: with ``kappa^2 <= GAMMA_SLACK * kappa_min^2 + margin``: its central point has slack.
GAMMA_SLACK = 1.02


@dataclass
class LmiProblem:
    """One LMI problem: the family, its data and the cvxpy objects.

    ``problem`` minimises ``kappa^2`` for the attenuation families and is a pure
    feasibility problem otherwise; ``feasibility`` (attenuation families only) asks
    ``kappa^2 <= kappa_bound`` with no objective, whose interior-point answer is central.
    ``data`` is the family's data plus its exact reductions (what the solver sees);
    ``check_data`` is without the reductions (what the verification assembles).
    ``lifted``: the blocks were given to the solver through the exact lift of
    :mod:`observer.lmi.lift`; ``solver_options`` are Clarabel's settings for this problem.
    """

    family: LmiFamily
    aug: AugmentedModel
    beta: float
    margin: float
    relaxation: str
    data: dict[str, Any]
    check_data: dict[str, Any]
    variables: list[Var]
    index: tuple[np.ndarray, np.ndarray, np.ndarray]
    shape: tuple[int, ...]
    x: Any
    problem: Any
    feasibility: Any
    kappa_bound: Any
    build_time_s: float
    lifted: bool = False
    solver_options: dict[str, Any] = field(default_factory=dict)

    def values(self, x: np.ndarray) -> dict[str, np.ndarray]:
        """The decision matrices at the decision vector ``x``."""
        return unpack(self.variables, x)


def _matrix_of(x, variables: list[Var], name: str):
    """The cvxpy affine expression of the (small, square) variable ``name``."""
    import cvxpy as cp

    offset = 0
    for v in variables:
        if v.name == name:
            break
        offset += v.size
    k = v.shape[-1]
    basis = np.stack([v.from_vector(np.eye(v.size)[c]) for c in range(v.size)], axis=-1)
    return cp.reshape(basis.reshape(k * k, v.size) @ x[offset : offset + v.size], (k, k),
                      order="C")


#: The lift of :mod:`observer.lmi.lift` is used from this many blocks on, where it at least
#: halves :func:`observer.lmi.lift.svec_cost`; smaller problems are solved as written (they
#: take well under a second either way, and keep their answers).
LIFT_MIN_BLOCKS = 64
#: Clarabel's settings for a lifted problem: the supernodal ``faer`` factorisation on one
#: thread (1.2x faster than ``qdldl`` on these dense cones, measured on
#: benchmarks/bench_synthesis.py ``near`` q = 8) and feasibility and gap tolerances of
#: 1e-7 (Clarabel's 1e-8 ends these problems "almost solved" one iteration later; kappa
#: agrees to 1e-6 relative).  A Clarabel without ``faer`` is retried with its defaults.
LIFTED_CLARABEL_OPTIONS = {"direct_solve_method": "faer", "max_threads": 1,
                           "tol_feas": 1e-7, "tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7}


def _lift(fam: LmiFamily, aug: AugmentedModel, data: dict[str, Any], index: BlockIndex,
          F, g: np.ndarray, shape: tuple[int, int, int]) -> Lift | None:
    """The exact lift of the family's blocks where it applies and pays (else None)."""
    from observer.lmi.lift import lift_common_principal, svec_cost

    K, s, _ = shape
    if fam.disturbance is None or K < LIFT_MIN_BLOCKS:
        return None
    group = np.ravel_multi_index((index[1], index[2]), (aug.q, aug.q))
    lifted = lift_common_principal(F, g, shape, group, fam.disturbance(aug, data))
    if lifted is None:
        return None
    (G, sc, _), (_, sb, _) = lifted.common[2], lifted.coupling[2]
    cost = svec_cost(np.r_[np.full(G, sc), np.full(K, sb)])
    return lifted if cost <= 0.5 * svec_cost(np.full(K, s)) else None


def _block_constraints(x, F, g: np.ndarray, shape: tuple[int, int, int], margin: float,
                       lifted: Lift | None) -> list:
    """Every block ``<= -margin I``, as written or through the exact lift."""
    import cvxpy as cp

    def eye(shape_: tuple[int, int, int]) -> np.ndarray:
        return np.broadcast_to(np.eye(shape_[1]), shape_)

    if lifted is None:
        blocks_expr = cp.reshape(F @ x + g, shape, order="C")
        return [cp.PSD(-blocks_expr - margin * eye(shape))]
    z = cp.hstack([x, cp.Variable(lifted.n_aux)])
    (Fa, ga, sha), (Fb, gb, shb) = lifted.common, lifted.coupling
    common = cp.reshape(Fa @ z + ga, sha, order="C")
    coupling = cp.reshape(Fb @ z + gb, shb, order="C")
    floor = margin * eye(shb).copy()
    floor[:, : lifted.n_coupled, : lifted.n_coupled] = 0.0
    return [cp.PSD(-common - margin * eye(sha)), cp.PSD(coupling - floor)]


def build_problem(fam: LmiFamily, aug: AugmentedModel, beta: float, margin: float,
                  relaxation: str, data: dict[str, Any]) -> LmiProblem:
    """The family's blocks as one batched PSD constraint plus normalisation (``>= I``).

    Exact reductions: the ``(i, j, h)`` copies that do not depend on ``h`` are dropped
    when ``Tt`` and ``U`` are common to all rules, and the family's own reductions (the
    identically-zero disturbance rows of ``l2``) are applied.
    """
    import cvxpy as cp

    t0 = time.perf_counter()
    solver_data = {**data, **(fam.reductions(aug, data) if fam.reductions else {})}
    variables = fam.variables(aug, data)
    index = index_grid(aug.q, relaxation, fam.outer(aug, data),
                       h_common=fam.collapse_h and outputs_common(aug))
    F, g, shape = affine_map(
        lambda v: assemble(fam, aug, beta, v, relaxation, solver_data, index), variables)
    x = cp.Variable(sum(v.size for v in variables))
    lifted = _lift(fam, aug, solver_data, index, F, g, shape)
    constraints = _block_constraints(x, F, g, shape, margin, lifted)
    for name in fam.lyapunov:
        Pm = _matrix_of(x, variables, name)
        constraints.append(Pm >> np.eye(Pm.shape[0]))
    if "tau" in (v.name for v in variables):
        constraints.append(_matrix_of(x, variables, "tau")[0, 0] >= 0)
    kappa_bound = cp.Parameter(nonneg=True, value=1e8)
    problem, feasibility = cp.Problem(cp.Minimize(0), constraints), None
    if fam.attenuation:
        # gamma = kappa^2 enters the blocks linearly: minimise it in one solve.
        k2 = _matrix_of(x, variables, fam.attenuation)[0, 0]
        constraints.append(k2 >= 0)
        problem = cp.Problem(cp.Minimize(k2), constraints)
        feasibility = cp.Problem(cp.Minimize(0), [*constraints, k2 <= kappa_bound])
    return LmiProblem(fam, aug, beta, margin, relaxation, solver_data, dict(data), variables,
                      index, shape, x, problem, feasibility, kappa_bound,
                      time.perf_counter() - t0, lifted is not None,
                      dict(LIFTED_CLARABEL_OPTIONS) if lifted is not None else {})


# ------------------------------------------------------------------------------- solve
def _solve(problem, solver: str, options: dict[str, Any] | None = None) -> bool:
    """Solve with ``solver`` (Clarabel with ``options``, retried with its defaults if those
    raise); False when it raised SolverError."""
    kwargs = {"canon_backend": "SCIPY"}
    with warnings.catch_warnings():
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
    if _solve(problem, solver, options):
        return solver
    if solver != "SCS" and _solve(problem, "SCS"):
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


def _returned_point(lp: LmiProblem, problem) -> np.ndarray | None:
    if problem.status not in _SOLUTION_STATUSES or lp.x.value is None:
        return None
    return np.asarray(lp.x.value, dtype=float).copy()


def _check(lp: LmiProblem, x: np.ndarray):
    """The shared certificate check on the full set of blocks, without reductions."""
    return check_point(lp.family, lp.aug, lp.beta, lp.values(x), lp.margin,
                       relaxation=lp.relaxation, data=lp.check_data)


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
    x = _returned_point(lp, lp.problem) if _solve(lp.problem, solver, lp.solver_options) \
        else None
    if x is not None and _check(lp, x).blocks_hold:
        return x, str(lp.problem.status), solver, None
    if x is not None:
        gamma = float(lp.values(x)[lp.family.attenuation][0, 0])
        lp.kappa_bound.value = max(GAMMA_SLACK * gamma, 0.0) + lp.margin
        used = _solve_with_fallback(lp.feasibility, lp.family.name, solver, lp.solver_options)
        return _returned_point(lp, lp.feasibility), str(lp.feasibility.status), used, None
    return _bisect_attenuation(lp, solver)


def _feasible_at(lp: LmiProblem, solver: str, gamma: float
                 ) -> tuple[np.ndarray | None, str, str]:
    """A verified point with ``kappa^2 <= gamma`` (None: none found), the solver used and
    the solve's status."""
    lp.kappa_bound.value = gamma
    used = _solve_with_fallback(lp.feasibility, lp.family.name, solver, lp.solver_options)
    x = _returned_point(lp, lp.feasibility)
    return (x if x is not None and _check(lp, x).blocks_hold else None), used, \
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
        x, status = _returned_point(lp, lp.problem), str(lp.problem.status)
    compile_time = _compile_time(lp.problem, lp.feasibility)
    elapsed = time.perf_counter() - t1
    return SolveOutcome(x, status, used, compile_time,
                        max(elapsed - compile_time, 0.0), note)


# ------------------------------------------------------------------------------ verify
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


def _validate_solver(solver) -> str:
    """``solver`` upper-cased, refused unless an installed SDP solver (no silent SCS)."""
    if not isinstance(solver, str):
        raise ArgumentTypeError(f"solver: expected a cvxpy solver name, got "
                                f"{type(solver).__name__} {solver!r:.40}")
    if not solver_available(solver.upper()):
        raise ParameterError(f"solver: {solver!r:.40} is not an installed cvxpy solver of "
                             f"semidefinite programs; choose from {', '.join(sdp_solvers())}")
    return solver.upper()


def _validate(aug, method, beta, margin, relaxation, solver, lipschitz_constant,
              vertices, plant=None) -> tuple[FamilyArguments, float, str]:
    """The arguments of :func:`synthesize`, checked: the family's, the margin, the solver."""
    args = family_arguments(aug, method, beta, relaxation, lipschitz_constant, vertices, plant)
    return args, positive_number("margin", margin), _validate_solver(solver)


def _certified_quantities(result: SynthesisResult, lp: LmiProblem,
                          values: dict[str, np.ndarray]) -> None:
    """Gains (eq. 33), their decay (eq. 28) and the attenuation of a verified point."""
    main = values[lp.family.lyapunov[0]]
    result.feasible = True
    W = np.linalg.solve(main, values["L"])
    result.gains = W
    result.psi_radii = psi_spectral_radii(lp.aug, W)
    result.achieved_decay = float(result.psi_radii.max())
    if lp.family.attenuation:
        result.kappa = float(np.sqrt(max(float(values[lp.family.attenuation][0, 0]), 0.0)))
    if lp.family.name == "l2":
        # V+ <= b^2 V + kappa^2 |w|^2 gives limsup V <= kappa^2 w^2 / (1 - b^2),
        # and |gamma1|^2 <= V / lambda_min(P) (P >= I is asked, >= 0.5 checked).
        result.ultimate_bound_gain = result.kappa / float(
            np.sqrt((1.0 - lp.beta**2) * np.linalg.eigvalsh(main)[0]))


def verify(lp: LmiProblem, outcome: SolveOutcome, result: SynthesisResult
           ) -> tuple[dict[str, np.ndarray] | None, list[str]]:
    """Check the returned point (:func:`observer.certificate.check_point`) into ``result``.

    Returns the decision matrices at the point (None: no point) and the sentences that
    say why it is no certificate (empty when it is one).
    """
    if outcome.x is None:
        return None, [f"the solver found no point (status {outcome.status!r})"]
    values = lp.values(outcome.x)
    check = _check(lp, outcome.x)
    result.max_block_eigenvalue = check.max_block_eigenvalue
    result.worst_block = [int(a) + 1 for a in check.worst_block]
    result.lyapunov = {name: values[name] for name in lp.family.lyapunov}
    ev = np.linalg.eigvalsh(values[lp.family.lyapunov[0]])
    result.condition_number = float(ev[-1] / ev[0]) if ev[0] > 0 else float("inf")
    problems = check.problems(outcome.status)
    if not problems:
        _certified_quantities(result, lp, values)
    return values, problems


# ----------------------------------------------------------------------------- explain
def explain(result: SynthesisResult, lp: LmiProblem, values: dict[str, np.ndarray] | None,
            problems: list[str]) -> None:
    """Findings from the matrices, and the reason of an infeasible answer."""
    # "paper" reaches a solve only when none of its obstructions holds (synthesize
    # answers from them otherwise); detectability is not its question.
    if lp.family.name != "paper":
        det = detectability_findings(lp.aug, lp.beta, lp.data.get("vertices"))
        result.findings.extend(det)
        if not result.feasible:
            if det:
                problems = det + problems
            elif values is None:  # no point at all: say where the obstruction lies
                problems.append(common_lyapunov_sentence(lp.beta))
    if not result.feasible:
        result.reason = _reason(problems)


def _reason(problems: list[str]) -> str:
    return " ".join(p[0].upper() + p[1:] + ("" if p.endswith(".") else ".") for p in problems)


def _diagnosed_infeasible(fam: LmiFamily, aug: AugmentedModel, beta: float, margin: float,
                          relaxation: str, obstructions: list[str]) -> SynthesisResult:
    """The answer of a problem that a necessary condition already refutes: no solve."""
    t0 = time.perf_counter()
    zero = {v.name: np.zeros(v.shape) for v in fam.variables(aug, {})}
    K, s, _ = assemble(fam, aug, beta, zero, relaxation, {}).shape
    result = SynthesisResult(
        method=fam.name, beta=float(beta), margin=float(margin), relaxation=relaxation,
        feasible=False, status="infeasible", solver="none", n_blocks=int(K),
        block_size=int(s), n_variables=int(sum(v.size for v in fam.variables(aug, {}))),
        findings=[*obstructions, "answered from these necessary conditions, without a solve"],
    )
    result.reason = _reason(obstructions)
    result.build_time_s = time.perf_counter() - t0  # the diagnosis (of the matrices)
    return result


# --------------------------------------------------------------------------- synthesize
def synthesize(
    aug: AugmentedModel,
    method: Method = "decay",
    beta: float = 0.9,
    *,
    margin: float = 1e-4,
    relaxation: Relaxation = "none",
    solver: str = "CLARABEL",
    lipschitz_constant: float | None = None,
    vertices: np.ndarray | None = None,
    plant: dict[str, np.ndarray] | None = None,
    residual: bool = False,
    options: dict | None = None,
) -> SynthesisResult:
    """Compute observer gains ``W_j`` from an LMI and verify the certificate.

    Parameters
    ----------
    aug : AugmentedModel
        The augmented model of eq. (16) (see :func:`observer.decomposition.augmented_model`).
    method : str
        One of :data:`observer.vocabulary.METHODS`; see the module docstring.
    beta : float
        Decay rate ``0 < beta < 1`` (eq. 36).
    margin : float
        Each block is asked to satisfy ``block <= -margin I`` with the Lyapunov matrices
        normalised (``P >= I``); the returned point is accepted when the largest block
        eigenvalue is ``<= -margin / 2`` (the other half absorbs solver tolerance).
    relaxation : {"none", "tanaka-wang"}
        Sum relaxation over ``(j, h)``; the paper's theorem uses ``"none"``.
    solver : str
        Name of an installed cvxpy solver of semidefinite programs (:func:`sdp_solvers`,
        case-insensitive); Clarabel by default.  A known solver that raises during the
        solve is retried with SCS (indirect), and ``result.solver`` says so.
    lipschitz_constant : float, optional
        ``ell`` with ``|Delta| <= ell |gamma1|`` on the region of interest; required for
        ``"lipschitz"`` (the caller derives it from its premise and region).
    vertices : ndarray (nv, n1, n1), optional
        ``Qt(s_v)`` at the vertices of the premise-dependent part's range on the region
        of interest; required for ``"meanvalue"`` (docs/method.md section 9; for the robot
        :func:`testbed.robot_certificates.mean_value_vertices`).
    plant : dict of ndarray, optional
        ``robust``: the plant's matrices ``Qt`` (nv, n1, n1), ``Rt`` (nv, n1, m), ``Tt``
        (nv, p, n1), ``U`` (nv, p, m) of eq. (16), every rule of every vertex of the
        stated parameter box (:func:`testbed.robot_certificates.parameter_box_plant`).
    residual : bool
        ``robust``: add an unmodelled residual in the plant's update to the disturbance.
    options : dict, optional
        ``separation``: its weights (:class:`observer.lmi.separation.SeparationWeights`);
        ``kalman_gains``: ``process``, ``measurement`` covariances and ``alpha``
        (:class:`observer.lmi.kalman_gains.KalmanNoise`).  These two methods run their own
        solves (:data:`observer.lmi.DRIVERS`, docs/method.md section 12).

    Returns
    -------
    SynthesisResult

    Raises
    ------
    ArgumentTypeError
        ``aug`` is no :class:`AugmentedModel`; ``method``, ``relaxation``, ``solver`` no
        string; ``beta``, ``margin``, ``lipschitz_constant`` no real number.
    ParameterError
        ``beta`` outside (0, 1), ``margin`` not positive and finite, unknown method or
        relaxation, a ``solver`` that is not an installed SDP solver of cvxpy (refused,
        not replaced by SCS), bad ``lipschitz_constant`` or ``vertices``.
    ModelError
        ``aug`` holds NaN or infinite entries.
    SynthesisError
        Every solver raised.

    References
    ----------
    Theorem, eq. (31)-(42) of the paper; docs/method.md sections 6-7; K. Tanaka, H. O. Wang,
    *Fuzzy Control Systems Design and Analysis* (2001) for the sum relaxation.
    """
    args, margin, solver = _validate(aug, method, beta, margin, relaxation, solver,
                                     lipschitz_constant, vertices, plant)
    method, beta, relaxation = args.method, args.beta, args.relaxation
    lipschitz_constant, vertices, fam = args.lipschitz_constant, args.vertices, family(method)
    if method in DRIVERS:
        return SynthesisResult(**DRIVERS[method](aug, beta, margin, relaxation, solver,
                                                 vertices, options))
    if method == "paper" and (obstructions := paper_obstructions(aug, beta)):
        return _diagnosed_infeasible(fam, aug, beta, margin, relaxation, obstructions)
    data = {"ell": lipschitz_constant, "vertices": vertices, "plant": args.plant,
            "residual": bool(residual)}
    lp = build_problem(fam, aug, beta, margin, relaxation, data)
    outcome = solve_problem(lp, solver)
    K, s, _ = lp.shape
    result = SynthesisResult(
        method=method, beta=float(beta), margin=float(margin), relaxation=relaxation,
        feasible=False, status=outcome.status, solver=outcome.solver, n_blocks=int(K),
        block_size=int(s), n_variables=int(sum(v.size for v in lp.variables)),
        lipschitz_constant=None if lipschitz_constant is None else float(lipschitz_constant),
        build_time_s=lp.build_time_s, compile_time_s=outcome.compile_time_s,
        solve_time_s=outcome.solve_time_s,
    )
    if outcome.status not in _KNOWN_STATUSES:
        result.findings.append(
            f"unrecognised solver status {outcome.status!r}: treated as no solution")
    if outcome.note is not None:
        result.findings.append(outcome.note)
    values, problems = verify(lp, outcome, result)
    explain(result, lp, values, problems)
    return result
