"""Build: one LMI family's blocks as one cvxpy problem (the first stage of
:func:`observer.synthesize`).

The family's blocks are an affine map of the decision vector
(:func:`observer.lmi.core.affine_map`), given to the solver as one batched PSD constraint
``block <= -margin I`` (or through the exact lift of :mod:`observer.lmi.lift` where it
pays), with the Lyapunov matrices normalised (``>= I``; every LMI is homogeneous).  The
verification assembles the same family's blocks at the returned point
(:meth:`LmiProblem.check`, :func:`observer.certificate.check_point`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from observer.certificate import PointCheck, check_point
from observer.decomposition import AugmentedModel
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

if TYPE_CHECKING:
    from observer.lmi.lift import Lift

__all__ = ["LIFTED_CLARABEL_OPTIONS", "LIFT_MIN_BLOCKS", "LmiProblem", "build_problem"]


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

    def check(self, x: np.ndarray) -> PointCheck:
        """The shared certificate check at ``x`` on the full set of blocks, without the
        reductions (:func:`observer.certificate.check_point`)."""
        return check_point(self.family, self.aug, self.beta, self.values(x), self.margin,
                           relaxation=self.relaxation, data=self.check_data)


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
