"""What :func:`observer.synthesize` returns: :class:`SynthesisResult` and its JSON form.

The last stage of the pipeline of :mod:`observer.synthesis` (build, solve, verify, explain)
fills it; the methods that run their own solves (:data:`observer.lmi.DRIVERS`) return its
keyword arguments.  Only verified quantities are set on a feasible result (eq. 28, 33).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SynthesisResult"]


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
