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

:func:`synthesize` is a pipeline, one module a stage: build
(:mod:`observer.synthesis_build`: the family's affine map and one cvxpy problem) -> solve
(:mod:`observer.synthesis_solve`: Clarabel, SCS if it raises) -> verify and explain
(:mod:`observer.synthesis_verify`: :func:`observer.certificate.check_point` assembles every
block at the returned point against the margin, a point that violates it is infeasible
whatever the solver's status said; the reason from :mod:`observer.diagnosis`) -> the
result (:mod:`observer.synthesis_result`).  The methods that run their own solves
(:data:`observer.lmi.DRIVERS`) are dispatched to.  This module keeps the pipeline's public
names importable from here.  Every LMI is homogeneous, so the Lyapunov matrices are
normalised (``>= I``) and each block is asked to be ``<= -margin I``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from observer.decomposition import AugmentedModel
from observer.lazy import lazy_attributes
from observer.lmi import family, lmi_blocks
from observer.lmi.arguments import FamilyArguments, family_arguments
from observer.synthesis_result import SynthesisResult
from observer.synthesis_solve import (
    BISECTION_RATIO,
    BISECTION_SOLVES,
    GAMMA_SLACK,
    KNOWN_STATUSES,
    SDP_SOLVER_MODULES,
    SolveOutcome,
    sdp_solvers,
    solve_problem,
    solver_available,
    validate_solver,
)
from observer.validation import positive_number
from observer.vocabulary import METHODS, Method, Relaxation

if TYPE_CHECKING:  # the names as the tools see them; at run time: __getattr__
    from observer.diagnosis import psi_spectral_radii
    from observer.synthesis_build import (
        LIFT_MIN_BLOCKS,
        LIFTED_CLARABEL_OPTIONS,
        LmiProblem,
        build_problem,
    )
    from observer.synthesis_verify import explain, verify

#: The build and verify stages' public names, imported on first use (PEP 562): a cached
#: synthesis (:func:`observer.cache.cached_synthesize` on a hit) checks its arguments
#: here and builds, verifies and diagnoses nothing.
_LAZY = {
    "LIFT_MIN_BLOCKS": "observer.synthesis_build",
    "LIFTED_CLARABEL_OPTIONS": "observer.synthesis_build",
    "LmiProblem": "observer.synthesis_build",
    "build_problem": "observer.synthesis_build",
    "explain": "observer.synthesis_verify",
    "verify": "observer.synthesis_verify",
    "psi_spectral_radii": "observer.diagnosis",
}

__all__ = [
    "BISECTION_RATIO",
    "BISECTION_SOLVES",
    "GAMMA_SLACK",
    "LIFTED_CLARABEL_OPTIONS",
    "LIFT_MIN_BLOCKS",
    "METHODS",
    "SDP_SOLVER_MODULES",
    "LmiProblem",
    "SolveOutcome",
    "SynthesisResult",
    "build_problem",
    "explain",
    "lmi_blocks",
    "psi_spectral_radii",
    "sdp_solvers",
    "solve_problem",
    "solver_available",
    "synthesize",
    "verify",
]


def _validate(aug, method, beta, margin, relaxation, solver, lipschitz_constant,
              vertices, plant=None) -> tuple[FamilyArguments, float, str]:
    """The arguments of :func:`synthesize`, checked: the family's, the margin, the solver."""
    args = family_arguments(aug, method, beta, relaxation, lipschitz_constant, vertices, plant)
    return args, positive_number("margin", margin), validate_solver(solver)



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
    from observer.diagnosis import paper_obstructions  # the stages: not on a cache hit
    from observer.lmi import DRIVERS
    from observer.synthesis_build import build_problem
    from observer.synthesis_verify import diagnosed_infeasible, explain, verify

    args, margin, solver = _validate(aug, method, beta, margin, relaxation, solver,
                                     lipschitz_constant, vertices, plant)
    method, beta, relaxation = args.method, args.beta, args.relaxation
    lipschitz_constant, vertices, fam = args.lipschitz_constant, args.vertices, family(method)
    if method in DRIVERS:
        return SynthesisResult(**DRIVERS[method](aug, beta, margin, relaxation, solver,
                                                 vertices, options))
    if method == "paper" and (obstructions := paper_obstructions(aug, beta)):
        return diagnosed_infeasible(fam, aug, beta, margin, relaxation, obstructions)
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
    if outcome.status not in KNOWN_STATUSES:
        result.findings.append(
            f"unrecognised solver status {outcome.status!r}: treated as no solution")
    if outcome.note is not None:
        result.findings.append(outcome.note)
    values, problems = verify(lp, outcome, result)
    explain(result, lp, values, problems)
    return result


__getattr__ = lazy_attributes(__name__, globals(), _LAZY)
