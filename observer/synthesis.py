"""LMI synthesis of the observer gains ``W_j`` of eq. (17), with self-checked certificates.

Three methods (``method=``):

``"paper"``
    Theorem (31) of the paper, built from (28)-(30) and (38)-(40) with ``L_j = Y1 W_j`` and
    a Schur complement, for every ``(i, j, h)``.  It cannot be satisfied for any model with
    an input or a fault (``../shared/notes/method.md`` section 6); the result says why,
    computed from the matrices.
``"decay"``
    A common ``P > 0`` and ``L_j`` with
    ``[[-b^2 P, (P Qt_j - L_j Tt_h)'], [P Qt_j - L_j Tt_h, -P]] < 0`` for all ``(j, h)``
    (method.md section 7); exact decay rate ``b`` of the error when the premise is known.
``"lipschitz"``
    The premise mismatch ``Delta`` (the second term of eq. 27) treated as Lipschitz in the
    error on a stated bounded region, ``|Delta| <= ell |gamma1|``; with the S-procedure
    ``[[-b^2 P + tau ell^2 I, 0, (P psi)'], [0, -tau I, P], [P psi, P, -P]] < 0`` for all
    ``(j, h)`` certifies decay rate ``b`` of the error *with* the unmeasured premise, as long
    as the trajectory stays in the region where ``ell`` holds.  Needs ``Tt_i``, ``U_i``
    common to all rules (then ``Delta`` does not depend on the gains).
``"noise"``
    Decay rate ``b`` plus the smallest l2 gain ``kappa`` from measurement noise ``v``
    (``y = Tt X1 + v``, so ``gamma1+ = psi gamma1 + W v``) to the fault-estimation error
    ``Cz gamma1`` (bounded-real lemma): ``[[-b^2 P, 0, (P psi)', Cz'], [0, -kappa^2 I, L_j',
    0], [P psi, L_j, -P, 0], [Cz, 0, 0, -I]] < 0`` for all ``(j, h)``.  The trade-off of
    speed against noise, which ``decay`` ignores.
``"l2"``
    The decay LMI plus the premise-mismatch term ``w = [X1; u]`` as a disturbance, with
    minimal attenuation ``kappa``: ``V+ - b^2 V <= kappa^2 |w|^2`` for all ``(i, j, h)``.

Every LMI is homogeneous, so the Lyapunov matrices are normalised (``P >= I``), each block
is asked to be ``<= -margin I``, and the returned point is verified here: every block is
assembled at the solution and its largest eigenvalue reported.  A point that violates the
margin is infeasible whatever the solver's status said.

Implementation: each method's blocks are written once, in numpy, as a function of the
decision matrices (:func:`lmi_blocks`).  They are affine in the decisions, so the solver's
constraint ``vec(blocks) = F x + g`` is obtained by evaluating that function at the basis
vectors of the decision space, and is passed to cvxpy as one batched PSD constraint (one
cone per block).  The same function evaluated at the solution is the verification.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import scipy.sparse as sp

from observer.decomposition import AugmentedModel
from observer.exceptions import SynthesisError

__all__ = ["METHODS", "SynthesisResult", "lmi_blocks", "synthesize"]

METHODS = ("paper", "decay", "l2", "lipschitz", "noise")
Method = Literal["paper", "decay", "l2", "lipschitz", "noise"]
Relaxation = Literal["none", "tanaka-wang"]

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


# --------------------------------------------------------------------------- variables
@dataclass(frozen=True)
class _Var:
    name: str
    shape: tuple[int, ...]
    symmetric: bool

    @property
    def size(self) -> int:
        if self.symmetric:
            k = self.shape[-1]
            return int(np.prod(self.shape[:-2], dtype=int)) * k * (k + 1) // 2
        return int(np.prod(self.shape, dtype=int))

    def from_vector(self, x: np.ndarray) -> np.ndarray:
        if not self.symmetric:
            return x.reshape(self.shape)
        k = self.shape[-1]
        iu = np.triu_indices(k)
        lead = int(np.prod(self.shape[:-2], dtype=int))
        out = np.zeros((lead, k, k))
        out[:, iu[0], iu[1]] = x.reshape(lead, -1)
        out = out + np.swapaxes(out, -1, -2) - out * np.eye(k)
        return out.reshape(self.shape)


def _unpack(variables: list[_Var], x: np.ndarray) -> dict[str, np.ndarray]:
    out, offset = {}, 0
    for v in variables:
        out[v.name] = v.from_vector(x[offset : offset + v.size])
        offset += v.size
    return out


def _variables(method: str, aug: AugmentedModel) -> list[_Var]:
    n1, p, q = aug.n1, aug.p, aug.q
    if method == "paper":
        return [
            _Var("Y1", (n1, n1), True),
            _Var("Y2", (n1, n1), True),
            _Var("L", (q, n1, p), False),
        ]
    variables = [_Var("P", (n1, n1), True), _Var("L", (q, n1, p), False)]
    if method in ("l2", "noise"):
        variables.append(_Var("kappa2", (1, 1), True))
    if method == "lipschitz":
        variables.append(_Var("tau", (1, 1), True))
    return variables


# ------------------------------------------------------------------------------ blocks
def _index_grid(q: int, relaxation: str, triple: bool) -> tuple[np.ndarray, ...]:
    """Indices (i, j, h) of the blocks; Tanaka-Wang keeps j <= h."""
    rng = np.arange(q)
    if triple:
        ii, jj, hh = (a.ravel() for a in np.meshgrid(rng, rng, rng, indexing="ij"))
    else:
        jj, hh = (a.ravel() for a in np.meshgrid(rng, rng, indexing="ij"))
        ii = np.zeros_like(jj)
    if relaxation == "tanaka-wang":
        keep = jj <= hh
        ii, jj, hh = ii[keep], jj[keep], hh[keep]
    return ii, jj, hh


def _full_blocks(method: str, aug: AugmentedModel, beta: float, v: dict, idx) -> np.ndarray:
    """Blocks Gamma_(i, j, h) for the index triples ``idx``, without relaxation."""
    ii, jj, hh = idx
    Qt, Tt, Rt, U = aug.Qt, aug.Tt, aug.Rt, aug.U
    n1, m = aug.n1, aug.m
    K = ii.size
    b2 = beta**2
    L = v["L"]
    if method == "paper":
        Y1, Y2 = v["Y1"], v["Y2"]
        A1 = Y1 @ Qt[jj] - L[jj] @ Tt[hh]
        A2 = L[jj] @ (Tt[ii] - Tt[hh]) - Y1 @ (Qt[ii] - Qt[jj])
        A3 = L[jj] @ (U[ii] - U[hh]) - Y1 @ (Rt[ii] - Rt[jj])
        G = np.concatenate([np.zeros((K, n1, n1)), Qt[ii], Rt[ii]], axis=2)
        tl = np.swapaxes(G, 1, 2) @ Y2 @ G
        tl[:, :n1, :n1] -= b2 * Y1
        tl[:, n1 : 2 * n1, n1 : 2 * n1] -= b2 * Y2
        Y1Phi = np.concatenate([A1, A2, A3], axis=2)
        top = np.concatenate([tl, np.swapaxes(Y1Phi, 1, 2)], axis=2)
        bottom = np.concatenate([Y1Phi, np.broadcast_to(-Y1, (K, n1, n1))], axis=2)
        return np.concatenate([top, bottom], axis=1)
    P = v["P"]
    A1 = P @ Qt[jj] - L[jj] @ Tt[hh]
    negP = np.broadcast_to(-P, (K, n1, n1))
    if method == "decay":
        top = np.concatenate([b2 * negP, np.swapaxes(A1, 1, 2)], axis=2)
        bottom = np.concatenate([A1, negP], axis=2)
        return np.concatenate([top, bottom], axis=1)
    if method == "noise":
        k2 = v["kappa2"][0, 0]
        p = aug.p
        # performance output: the fault part of the error (all of it without faults)
        nz = aug.n_f if aug.n_f else n1
        Cz = np.eye(n1)[n1 - nz :]
        Czb = np.broadcast_to(Cz, (K, nz, n1))
        Lj = L[jj]
        z = np.zeros
        row1 = np.concatenate([b2 * negP, z((K, n1, p)), np.swapaxes(A1, 1, 2),
                               np.swapaxes(Czb, 1, 2)], axis=2)
        row2 = np.concatenate([z((K, p, n1)), np.broadcast_to(-k2 * np.eye(p), (K, p, p)),
                               np.swapaxes(Lj, 1, 2), z((K, p, nz))], axis=2)
        row3 = np.concatenate([A1, Lj, negP, z((K, n1, nz))], axis=2)
        row4 = np.concatenate([Czb, z((K, nz, p)), z((K, nz, n1)),
                               np.broadcast_to(-np.eye(nz), (K, nz, nz))], axis=2)
        return np.concatenate([row1, row2, row3, row4], axis=1)
    if method == "lipschitz":
        tau = v["tau"][0, 0]
        ell2 = float(v["ell"]) ** 2
        eye = np.broadcast_to(np.eye(n1), (K, n1, n1))
        zero = np.zeros((K, n1, n1))
        posP = -negP
        row1 = np.concatenate([b2 * negP + tau * ell2 * eye, zero, np.swapaxes(A1, 1, 2)],
                              axis=2)
        row2 = np.concatenate([zero, -tau * eye, posP], axis=2)
        row3 = np.concatenate([A1, posP, negP], axis=2)
        return np.concatenate([row1, row2, row3], axis=1)
    if method == "l2":
        k2 = v["kappa2"][0, 0]
        PG = np.concatenate(
            [
                L[jj] @ (Tt[ii] - Tt[hh]) - P @ (Qt[ii] - Qt[jj]),
                L[jj] @ (U[ii] - U[hh]) - P @ (Rt[ii] - Rt[jj]),
            ],
            axis=2,
        )
        nw = n1 + m
        row1 = np.concatenate(
            [b2 * negP, np.zeros((K, n1, nw)), np.swapaxes(A1, 1, 2)], axis=2
        )
        row2 = np.concatenate(
            [np.zeros((K, nw, n1)), np.broadcast_to(-k2 * np.eye(nw), (K, nw, nw)),
             np.swapaxes(PG, 1, 2)],
            axis=2,
        )
        row3 = np.concatenate([A1, PG, negP], axis=2)
        return np.concatenate([row1, row2, row3], axis=1)
    raise ValueError(f"method: unknown LMI method {method!r}; choose from {METHODS}")


def lmi_blocks(
    method: str,
    aug: AugmentedModel,
    beta: float,
    values: dict[str, np.ndarray],
    relaxation: str = "none",
    lipschitz_constant: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Assemble every LMI block of ``method`` at given decision matrices.

    Parameters
    ----------
    method : {"paper", "decay", "l2", "lipschitz", "noise"}
    aug : AugmentedModel
        Eq. (16).
    beta : float
        Decay rate, ``0 < beta < 1`` (eq. 36).
    values : dict
        ``paper``: ``Y1, Y2`` (n1, n1), ``L`` (q, n1, p); ``decay``: ``P``, ``L``;
        ``l2``, ``noise``: ``P``, ``L``, ``kappa2`` (1, 1); ``lipschitz``: ``P``, ``L``,
        ``tau`` (1, 1).
    relaxation : {"none", "tanaka-wang"}
        ``"none"``: one block per (i, j, h) (paper) or (j, h) (decay); ``"tanaka-wang"``:
        ``Gamma_jj`` and ``Gamma_jh + Gamma_hj`` for ``j < h``.

    Returns
    -------
    blocks : ndarray, shape (K, s, s)
        Symmetric blocks; the LMI holds when each is negative definite.
    index : ndarray, shape (K, 3)
        The rule indices ``(i, j, h)`` (0-based) of each block (``i = 0`` for decay).

    References
    ----------
    Eq. (28)-(31) and (38)-(42) of the paper; method.md sections 6-7.
    """
    triple = method in ("paper", "l2")
    idx = _index_grid(aug.q, relaxation, triple)
    if method == "lipschitz":
        values = {**values, "ell": lipschitz_constant}
    blocks = _full_blocks(method, aug, beta, values, idx)
    if relaxation == "tanaka-wang":
        ii, jj, hh = idx
        off = jj < hh
        swapped = _full_blocks(method, aug, beta, values, (ii[off], hh[off], jj[off]))
        blocks = blocks.copy()
        blocks[off] = blocks[off] + swapped
    elif relaxation != "none":
        raise ValueError(f"relaxation: must be 'none' or 'tanaka-wang', got {relaxation!r}")
    return blocks, np.stack(idx, axis=1)


def _affine_map(method, aug, beta, variables, relaxation, ell=None):
    """``vec(blocks(x)) = F x + g`` by evaluating the blocks at basis vectors."""
    nx = sum(v.size for v in variables)
    zero = np.zeros(nx)
    g_blocks, index = lmi_blocks(method, aug, beta, _unpack(variables, zero), relaxation, ell)
    g = g_blocks.ravel()
    rows, cols, vals = [], [], []
    for k in range(nx):
        e = zero.copy()
        e[k] = 1.0
        col = lmi_blocks(method, aug, beta, _unpack(variables, e), relaxation, ell)[0].ravel()
        col = col - g
        nz = np.flatnonzero(col)
        rows.append(nz)
        cols.append(np.full(nz.size, k))
        vals.append(col[nz])
    F = sp.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(g.size, nx),
    )
    return F, g, g_blocks.shape, index


# ------------------------------------------------------------------------------ result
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


# ---------------------------------------------------------------------------- analysis
def psi_spectral_radii(aug: AugmentedModel, gains: np.ndarray) -> np.ndarray:
    """``rho(Qt_j - W_j Tt_h)`` for every (j, h) (eq. 28), shape (q, q)."""
    psi = aug.Qt[:, None] - gains[:, None] @ aug.Tt[None, :]
    return np.max(np.abs(np.linalg.eigvals(psi)), axis=-1)


def _paper_obstructions(aug: AugmentedModel, beta: float, y2: np.ndarray | None) -> list[str]:
    """Necessary conditions of Theorem (31) that fail, computed from the matrices."""
    m = aug.m
    out = []
    if m > 0:
        if y2 is not None:
            ublocks = np.swapaxes(aug.Rt, 1, 2) @ y2 @ aug.Rt
            mins = np.linalg.eigvalsh(ublocks).min(axis=1)
            val = f"; at the solver's last point its smallest eigenvalue is {mins.min():.3g}"
        else:
            val = ""
        out.append(
            f"The diagonal block of (31) that belongs to the input u_k equals "
            f"Rt_i' Y2 Rt_i + Xi_ijh' Y1 Xi_ijh (eq. 40, sigma_33), a sum of positive "
            f"semidefinite terms for every Y1, Y2 > 0; a negative definite matrix cannot "
            f"have a positive semidefinite diagonal block, so no Y1, Y2, L_j satisfy (31) "
            f"for this model, which has m = {m} input(s){val}."
        )
    radii = np.max(np.abs(np.linalg.eigvals(aug.Qt)), axis=-1)
    unit = [int(np.sum(np.abs(np.abs(np.linalg.eigvals(Q)) - 1.0) < 1e-9)) for Q in aug.Qt]
    bad = [i for i in range(aug.q) if radii[i] >= beta]
    if bad:
        desc = ", ".join(
            f"rule {i + 1}: rho(Qt_i) = {radii[i]:.4g} with {unit[i]} eigenvalue(s) of "
            f"modulus 1" for i in bad
        )
        out.append(
            f"The block that belongs to the plant state X1 needs Qt_i' Y2 Qt_i - beta^2 Y2 "
            f"< 0 (eq. 40, sigma_22 minus a PSD term), i.e. spectral radius rho(Qt_i) < "
            f"beta = {beta:g}; but Qt_i = [[Q_i, S_i], [0, I]] has an eigenvalue 1 for each "
            f"of the {aug.n_f} fault channel(s) (eq. 16), so no Y2 can make that block decay "
            f"({desc}). The Lyapunov function (34) contains the plant's own state X1, which "
            f"holds the constant faults, and (36) asks it to decay."
        )
    return out


def _detectability_findings(aug: AugmentedModel, beta: float) -> list[str]:
    """Modes of each (Qt_j, Tt_j) with |z| >= beta that no gain can move (PBH)."""
    out = []
    for j in range(aug.q):
        eig = np.linalg.eigvals(aug.Qt[j])
        stuck = []
        for z in eig:
            if abs(z) >= beta:
                M = np.vstack([z * np.eye(aug.n1) - aug.Qt[j], aug.Tt[j]])
                s = np.linalg.svd(M, compute_uv=False)
                if s[-1] < 1e-9 * max(1.0, s[0]):
                    stuck.append(z)
        if stuck:
            out.append(
                f"rule {j + 1}: (Qt_j, Tt_j) has unobservable mode(s) "
                f"{', '.join(f'{complex(z):.4g}' for z in stuck)} with |z| >= beta = {beta:g}; "
                "no gain W_j can give decay rate beta"
            )
    return out


# ------------------------------------------------------------------------------- solve
def _solve(problem, solver: str) -> bool:
    """Solve with ``solver``; False when it raised SolverError."""
    kwargs = {"canon_backend": "SCIPY"}
    with warnings.catch_warnings():
        # cvxpy warns "Solution may be inaccurate"; the status is reported and every
        # returned point is verified here, so the warning adds nothing.
        warnings.simplefilter("ignore", UserWarning)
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


def synthesize(
    aug: AugmentedModel,
    method: Method = "decay",
    beta: float = 0.9,
    *,
    margin: float = 1e-4,
    relaxation: Relaxation = "none",
    solver: str = "CLARABEL",
    lipschitz_constant: float | None = None,
) -> SynthesisResult:
    """Compute observer gains ``W_j`` from an LMI and verify the certificate.

    Parameters
    ----------
    aug : AugmentedModel
        The augmented model of eq. (16) (see :func:`observer.decomposition.augmented_model`).
    method : {"paper", "decay", "l2", "lipschitz", "noise"}
        See the module docstring.
    beta : float
        Decay rate ``0 < beta < 1`` (eq. 36).
    lipschitz_constant : float, optional
        ``ell`` with ``|Delta| <= ell |gamma1|`` on the region of interest; required for
        ``"lipschitz"`` (the caller derives it from its premise and region).
    margin : float
        Each block is asked to satisfy ``block <= -margin I`` with the Lyapunov matrices
        normalised (``P >= I``); the returned point is accepted when the largest block
        eigenvalue is ``<= -margin / 2`` (the other half absorbs solver tolerance).
    relaxation : {"none", "tanaka-wang"}
        Sum relaxation over ``(j, h)``; the paper's theorem uses ``"none"``.
    solver : str
        cvxpy solver name; Clarabel by default, with a fallback to SCS (indirect) if it
        raises.

    Returns
    -------
    SynthesisResult

    Raises
    ------
    ValueError
        ``beta`` outside (0, 1), unknown method or relaxation, non-positive margin.
    SynthesisError
        Every solver raised.

    References
    ----------
    Theorem, eq. (31)-(42) of the paper; method.md sections 6-7; K. Tanaka, H. O. Wang,
    *Fuzzy Control Systems Design and Analysis* (2001) for the sum relaxation.
    """
    import cvxpy as cp

    if method not in METHODS:
        raise ValueError(f"method: unknown LMI method {method!r}; choose from {', '.join(METHODS)}")
    if not 0.0 < beta < 1.0:
        raise ValueError(f"beta: must lie in (0, 1), got {beta!r}")
    if not margin > 0.0:
        raise ValueError(f"margin: must be positive, got {margin!r}")
    if relaxation not in ("none", "tanaka-wang"):
        raise ValueError(f"relaxation: must be 'none' or 'tanaka-wang', got {relaxation!r}")
    if method == "lipschitz":
        if lipschitz_constant is None or not lipschitz_constant > 0:
            raise ValueError(
                f"lipschitz_constant: method 'lipschitz' needs a positive constant, got "
                f"{lipschitz_constant!r}"
            )
        if not (np.allclose(aug.Tt, aug.Tt[0]) and np.allclose(aug.U, aug.U[0])):
            raise ValueError(
                "method: 'lipschitz' needs Tt_i and U_i common to all rules (then the "
                "premise mismatch does not depend on the gains); use 'l2' for this model"
            )

    t0 = time.perf_counter()
    variables = _variables(method, aug)
    F, g, shape, index = _affine_map(method, aug, beta, variables, relaxation,
                                     lipschitz_constant)
    K, s, _ = shape
    nx = sum(v.size for v in variables)
    x = cp.Variable(nx)
    blocks_expr = cp.reshape(F @ x + g, (K, s, s), order="C")
    constraints = [cp.PSD(-blocks_expr - margin * np.broadcast_to(np.eye(s), (K, s, s)))]

    # Normalisation and the objective, on affine images of x.
    def affine_of(name):
        offset = 0
        for v in variables:
            if v.name == name:
                break
            offset += v.size
        v = next(v for v in variables if v.name == name)
        k = v.shape[-1]
        basis = np.stack([v.from_vector(np.eye(v.size)[c]) for c in range(v.size)], axis=-1)
        flat = basis.reshape(k * k, v.size)
        return cp.reshape(flat @ x[offset : offset + v.size], (k, k), order="C")

    lyap_names = ["Y1", "Y2"] if method == "paper" else ["P"]
    for name in lyap_names:
        Pm = affine_of(name)
        constraints.append(Pm >> np.eye(Pm.shape[0]))
    if method == "lipschitz":
        constraints.append(affine_of("tau")[0, 0] >= 0)
    kappa_bound = cp.Parameter(nonneg=True, value=1e8)
    if method in ("l2", "noise"):
        # Minimising kappa^2 directly drives the solver to an ill-conditioned boundary
        # (Clarabel raises there).  Instead: feasibility problems with kappa^2 <= c,
        # bisected on log c; each answer is a central point with a clear margin, and the
        # kappa reported is the one at the last verified point.
        k2 = affine_of("kappa2")[0, 0]
        constraints += [k2 >= 0, k2 <= kappa_bound]
    # A pure feasibility problem: the interior-point method then returns a central
    # point, far better conditioned than pushing an objective to a boundary.
    problem = cp.Problem(cp.Minimize(0), constraints)
    build = time.perf_counter() - t0

    def run(fallback: bool = True):
        used_here = solver
        ok = _solve(problem, solver)
        if not ok and not fallback:
            return None
        if not ok and solver != "SCS":
            used_here = "SCS"
            ok = _solve(problem, "SCS")
        if not ok:
            raise SynthesisError(f"{method}: every solver raised an error ({solver}, SCS)")
        return used_here

    def verified_point():
        if problem.status not in _SOLUTION_STATUSES or x.value is None:
            return None
        vals = _unpack(variables, np.asarray(x.value, dtype=float))
        blocks, _ = lmi_blocks(method, aug, beta, vals, relaxation, lipschitz_constant)
        if np.linalg.eigvalsh(blocks)[:, -1].max() > -0.5 * margin:
            return None
        return np.asarray(x.value, dtype=float).copy()

    t1 = time.perf_counter()
    used = run()
    compile_time = float(getattr(problem, "compilation_time", None) or 0.0)
    bisections = 0
    if method in ("l2", "noise"):
        best = verified_point()
        best_status, best_used = problem.status, used
        if best is not None:
            hi = float(_unpack(variables, best)["kappa2"][0, 0])
            lo = 0.0
            # kappa to within 10 % of the LMI's optimum: about six further solves.
            while bisections < 10 and (lo == 0.0 or hi / lo > 1.1**2) and hi > 1e-12:
                c = np.sqrt(hi * lo) if lo > 0 else hi / 100.0
                kappa_bound.value = c
                used_here = run(fallback=False)  # a raise near the boundary: infeasible
                bisections += 1
                point = None if used_here is None else verified_point()
                if point is None:
                    lo = c
                else:
                    best, best_status, best_used = point, problem.status, used_here
                    hi = float(_unpack(variables, point)["kappa2"][0, 0])
        x.value = best if best is not None else x.value
        status_override, used = best_status, best_used
    else:
        status_override = None
    elapsed = time.perf_counter() - t1
    status = str(status_override or problem.status)
    solve_time = max(elapsed - compile_time, 0.0)

    result = SynthesisResult(
        method=method,
        beta=float(beta),
        margin=float(margin),
        relaxation=relaxation,
        feasible=False,
        status=status,
        solver=used,
        n_blocks=int(K),
        block_size=int(s),
        n_variables=int(nx),
        lipschitz_constant=None if lipschitz_constant is None else float(lipschitz_constant),
        build_time_s=build,
        compile_time_s=compile_time,
        solve_time_s=solve_time,
    )
    if status not in _KNOWN_STATUSES:
        result.findings.append(f"unrecognised solver status {status!r}: treated as no solution")

    values = None
    if status in _SOLUTION_STATUSES and x.value is not None:
        values = _unpack(variables, np.asarray(x.value, dtype=float))
    problems: list[str] = []
    if values is not None:
        blocks, _ = lmi_blocks(method, aug, beta, values, relaxation, lipschitz_constant)
        eig_max = np.linalg.eigvalsh(blocks)[:, -1]
        worst = int(np.argmax(eig_max))
        result.max_block_eigenvalue = float(eig_max[worst])
        result.worst_block = [int(a) + 1 for a in index[worst]]
        lyap = {name: values[name] for name in lyap_names}
        result.lyapunov = lyap
        main = lyap[lyap_names[0]]
        ev = np.linalg.eigvalsh(main)
        result.condition_number = float(ev[-1] / ev[0]) if ev[0] > 0 else float("inf")
        min_lyap = min(np.linalg.eigvalsh(M)[0] for M in lyap.values())
        if result.max_block_eigenvalue > -0.5 * margin:
            problems.append(
                f"the solver returned status {status!r}, but at its point the largest block "
                f"eigenvalue is {result.max_block_eigenvalue:.3g} (block i, j, h = "
                f"{tuple(result.worst_block)}), which violates the requested margin "
                f"-{margin:g}: the certificate does not hold"
            )
        if min_lyap < 0.5:
            problems.append(
                f"the Lyapunov matrix's smallest eigenvalue is {min_lyap:.3g}, far below the "
                "normalisation >= 1 that was asked: the point is not a certificate"
            )
        if not problems:
            result.feasible = True
            W = np.linalg.solve(main, values["L"])
            result.gains = W
            radii = psi_spectral_radii(aug, W)
            result.psi_radii = radii
            result.achieved_decay = float(radii.max())
            if method == "noise":
                result.kappa = float(np.sqrt(max(float(values["kappa2"][0, 0]), 0.0)))
            if method == "l2":
                k2 = float(values["kappa2"][0, 0])
                result.kappa = float(np.sqrt(max(k2, 0.0)))
                # V+ <= b^2 V + kappa^2 |w|^2 gives limsup V <= kappa^2 w^2 / (1 - b^2),
                # and |gamma1|^2 <= V / lambda_min(P) (P >= I is asked, >= 0.5 checked).
                result.ultimate_bound_gain = result.kappa / float(
                    np.sqrt((1.0 - beta**2) * np.linalg.eigvalsh(main)[0]))
    else:
        problems.append(f"the solver found no point (status {status!r})")

    if method == "paper":
        y2 = values["Y2"] if values is not None else None
        obstructions = _paper_obstructions(aug, beta, y2)
        result.findings.extend(obstructions)
        if result.feasible and obstructions:  # cannot happen for a strict certificate
            result.feasible = False
            problems.append("a verified point contradicts a necessary condition")
        if not result.feasible:
            problems = obstructions + problems
    else:
        det = _detectability_findings(aug, beta)
        result.findings.extend(det)
        if not result.feasible:
            if det:
                problems = det + problems
            elif values is None:  # no point at all: say where the obstruction lies
                problems.append(
                    f"every pair (Qt_j, Tt_j) is detectable with rate beta = {beta:g} on its "
                    "own, so the obstruction is the common Lyapunov matrix P shared by all "
                    "rule pairs (j, h); try a larger beta or relaxation='tanaka-wang'"
                )
    if not result.feasible:
        result.reason = " ".join(p[0].upper() + p[1:] + ("" if p.endswith(".") else ".")
                                 for p in problems)
    return result
