"""Certificates for gains that are already fixed (any method): the best decay certified on a
region, and the largest region certified at a given decay.

Both rest on the mean-value LMI in ``P`` only (:mod:`observer.lmi.given_gains`, docs/method.md
section 9): ``[[-b^2 P, (P A)'], [P A, -P]] < 0`` for ``A = Qt(s_v) - W_j Tt_h`` at every
vertex ``s_v`` of the region and every ``(j, h)``.  For fixed ``b`` it is a feasibility
problem in ``P``; the best decay is found by bisection on ``b`` (feasibility is monotone in
``b``), the largest region by bisection on the region (the vertex polytope grows with it).
Every point a solver returns is checked by :func:`observer.certificate.check_point`; a
bisection step counts as feasible only on a verified point.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from observer.decomposition import AugmentedModel
from observer.exceptions import ArgumentTypeError, DimensionError, ParameterError
from observer.lmi.core import index_grid
from observer.lmi.given_gains import FAMILY, closed_loops
from observer.validation import positive_number, real_array, real_number

__all__ = ["Certificate", "certified_decay", "largest_certified_region"]

#: ``b`` just below 1: "any decay < 1" is tested there.
ANY_DECAY = 1.0 - 1e-6


@dataclass
class Certificate:
    """A decay certified on a region for fixed gains; :meth:`to_dict` is JSON-ready.

    Attributes
    ----------
    search : {"decay", "region"}
        What was searched: the best decay on a given region, or the largest region at a
        given decay.
    certified : bool
        A verified ``P`` exists for ``decay`` on ``region``.
    decay : float or None
        The certified decay rate ``b`` (the smallest found, for ``search = "decay"``).
    region : float or None
        The region the vertices were built for (the caller's unit, e.g. rad); None when
        the vertices were given as fixed matrices.
    lyapunov : ndarray or None
        The verified ``P``.
    max_block_eigenvalue : float or None
        At ``P``: the largest eigenvalue over the blocks (``<= -margin / 2``).
    lower_bound : float or None
        ``search = "decay"``: no decay below this is possible (the largest spectral
        radius of the vertex closed loops), or the last refuted ``b``.
    reason : str or None
        Why nothing is certified.
    n_solves : int
        Feasibility problems solved.
    """

    search: str
    certified: bool
    decay: float | None = None
    region: float | None = None
    lyapunov: np.ndarray | None = None
    max_block_eigenvalue: float | None = None
    lower_bound: float | None = None
    reason: str | None = None
    n_solves: int = 0

    def to_dict(self) -> dict:
        """Plain Python types only."""
        return {
            "search": self.search,
            "certified": bool(self.certified),
            "decay": self.decay,
            "region": self.region,
            "lyapunov": None if self.lyapunov is None else self.lyapunov.tolist(),
            "max_block_eigenvalue": self.max_block_eigenvalue,
            "lower_bound": self.lower_bound,
            "reason": self.reason,
            "n_solves": self.n_solves,
        }


def _feasible_p(aug: AugmentedModel, gains: np.ndarray, vertices: np.ndarray, beta: float,
                margin: float) -> tuple[np.ndarray, float] | None:
    """A verified ``P >= I`` for decay ``beta`` on ``vertices``, with its worst eigenvalue."""
    from observer.synthesis_build import build_problem
    from observer.synthesis_solve import returned_point, run_solver

    lp = build_problem(FAMILY, aug, beta, margin, "none",
                       {"vertices": vertices, "gains": gains})
    if not run_solver(lp.problem, "CLARABEL"):
        return None  # a raise near the boundary counts as infeasible
    x = returned_point(lp, lp.problem)
    if x is None:
        return None
    check = lp.check(x)
    return (lp.values(x)["P"], check.max_block_eigenvalue) if check.holds else None


def _spectral_floor(aug: AugmentedModel, gains: np.ndarray, vertices: np.ndarray) -> float:
    """``max rho(Qt(s_v) - W_j Tt_h)``: a necessary lower bound on any certified decay."""
    index = index_grid(aug.q, "none", len(vertices))
    A = closed_loops(aug, {"vertices": vertices, "gains": gains}, index)
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def _validated(aug: AugmentedModel, gains, vertices) -> tuple[np.ndarray, np.ndarray]:
    """Gains and vertices as finite real arrays of the model's shapes (typed errors)."""
    if not isinstance(aug, AugmentedModel):
        raise ArgumentTypeError(f"aug: expected an AugmentedModel, got {type(aug).__name__}")
    gains = real_array("gains", gains)
    vertices = real_array("vertices", vertices)
    if gains.shape != (aug.q, aug.n1, aug.p):
        raise DimensionError(f"gains: need shape {(aug.q, aug.n1, aug.p)}, got {gains.shape}")
    if vertices.ndim != 3 or vertices.shape[1:] != (aug.n1, aug.n1) or len(vertices) < 1:
        raise DimensionError(f"vertices: need shape (nv, {aug.n1}, {aug.n1}), got "
                             f"{vertices.shape}")
    return gains, vertices


def _checked_options(margin, tol) -> tuple[float, float]:
    return positive_number("margin", margin), positive_number("tol", tol)


def certified_decay(aug: AugmentedModel, gains: np.ndarray, vertices: np.ndarray, *,
                    region: float | None = None, margin: float = 1e-4, tol: float = 1e-3,
                    ) -> Certificate:
    """The best decay rate certified for ``gains`` on the vertex set (bisection on ``b``).

    Parameters
    ----------
    aug : AugmentedModel
    gains : ndarray (q, n1, p)
        ``W_j`` of eq. (17), from any method.
    vertices : ndarray (nv, n1, n1)
        ``Qt(s_v)`` at the vertices of the region (the rules ``Qt_i`` for the certificate
        with the premise known).
    region : float, optional
        Recorded in the result (the region the vertices were built for).
    margin : float
        Asked of each block, as in :func:`observer.synthesize`.
    tol : float
        Bisection stops when the refuted and the certified ``b`` are this close.

    Returns
    -------
    Certificate
        ``search = "decay"``; ``certified`` False when not even ``b = 1 - 1e-6`` has a
        verified ``P``.
    """
    gains, vertices = _validated(aug, gains, vertices)
    margin, tol = _checked_options(margin, tol)
    lo = _spectral_floor(aug, gains, vertices)
    out = Certificate("decay", False, region=region, lower_bound=lo)
    if lo >= ANY_DECAY:
        out.reason = (f"a vertex closed loop Qt(s_v) - W_j Tt_h has spectral radius "
                      f"{lo:.6g} >= 1: no decay can be certified on this region")
        return out
    hi, best = ANY_DECAY, _feasible_p(aug, gains, vertices, ANY_DECAY, margin)
    out.n_solves = 1
    if best is None:
        out.reason = ("no common quadratic Lyapunov matrix P certifies any decay < 1 for these "
                      "gains on this region (the LMI in P is infeasible at b = 1 - 1e-6)")
        return out
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        found = _feasible_p(aug, gains, vertices, mid, margin)
        out.n_solves += 1
        if found is None:
            lo = mid
        else:
            hi, best = mid, found
    out.certified, out.decay, out.lower_bound = True, float(hi), float(lo)
    out.lyapunov, out.max_block_eigenvalue = best
    return out


def largest_certified_region(aug: AugmentedModel, gains: np.ndarray,
                             vertices_of_region: Callable[[float], np.ndarray], beta: float,
                             *, region_max: float, margin: float = 1e-4, tol: float = 1e-3,
                             ) -> Certificate:
    """The largest region on which ``gains`` have a certified decay ``beta`` (bisection).

    Parameters
    ----------
    vertices_of_region : callable ``region -> ndarray (nv, n1, n1)``
        The vertex matrices as a function of the region (monotone: a larger region gives
        a larger polytope), e.g. :func:`testbed.robot_certificates.mean_value_vertices`.
    beta : float
        The decay asked (``ANY_DECAY`` for "any decay < 1").
    region_max : float
        The largest region considered (where the vertex description still holds).
    tol : float
        Bisection resolution on the region.

    Returns
    -------
    Certificate
        ``search = "region"``, ``region`` the largest certified region (None: not even
        ``tol``).
    """
    region_max = positive_number("region_max", region_max)
    beta = real_number("beta", beta)
    if not 0.0 < beta < 1.0:
        raise ParameterError(f"beta: must lie in (0, 1), got {beta!r}")
    margin, tol = _checked_options(margin, tol)
    if not callable(vertices_of_region):
        raise ArgumentTypeError("vertices_of_region: expected a callable region -> vertices")
    gains, _ = _validated(aug, gains, vertices_of_region(region_max))
    vertices_of_region = _checked_vertices_of(aug, vertices_of_region)
    out = Certificate("region", False, decay=float(beta))
    lo, hi = 0.0, float(region_max)
    best = None
    for probe in (region_max, tol):  # the whole range first, then the smallest region
        found = _feasible_p(aug, gains, vertices_of_region(probe), beta, margin)
        out.n_solves += 1
        if found is not None:
            lo, best = probe, found
            break
        hi = probe
    if best is None:
        out.reason = (f"no region of size >= {tol:g} has a certified decay {beta:g} for these "
                      "gains")
        return out
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        found = _feasible_p(aug, gains, vertices_of_region(mid), beta, margin)
        out.n_solves += 1
        if found is None:
            hi = mid
        else:
            lo, best = mid, found
    out.certified, out.region = True, float(lo)
    out.lyapunov, out.max_block_eigenvalue = best
    return out


def _checked_vertices_of(aug: AugmentedModel, vertices_of_region: Callable[[float], np.ndarray]
                         ) -> Callable[[float], np.ndarray]:
    """``vertices_of_region`` whose every answer is checked like the ``vertices`` argument."""
    def checked(region: float) -> np.ndarray:
        vertices = real_array("vertices_of_region(region)", vertices_of_region(region))
        if vertices.ndim != 3 or vertices.shape[1:] != (aug.n1, aug.n1) or len(vertices) < 1:
            raise DimensionError(f"vertices_of_region({region:g}): need shape (nv, {aug.n1}, "
                                 f"{aug.n1}), got {vertices.shape}")
        return vertices

    return checked
