"""Facts about an LMI problem computed from the matrices: why it cannot hold, and what the
gains achieve.  Used by :func:`observer.synthesize` to explain its answer."""

from __future__ import annotations

import numpy as np

from observer.assumptions import unobservable_modes
from observer.decomposition import AugmentedModel

__all__ = [
    "common_lyapunov_sentence",
    "detectability_findings",
    "paper_obstructions",
    "psi_spectral_radii",
]


def psi_spectral_radii(aug: AugmentedModel, gains: np.ndarray) -> np.ndarray:
    """``rho(Qt_j - W_j Tt_h)`` for every (j, h) (eq. 28), shape (q, q)."""
    psi = aug.Qt[:, None] - gains[:, None] @ aug.Tt[None, :]
    return np.max(np.abs(np.linalg.eigvals(psi)), axis=-1)


def paper_obstructions(aug: AugmentedModel, beta: float) -> list[str]:
    """Necessary conditions of Theorem (31) that fail, computed from the matrices."""
    m = aug.m
    out = []
    if m > 0:
        out.append(
            f"The diagonal block of (31) that belongs to the input u_k equals "
            f"Rt_i' Y2 Rt_i + Xi_ijh' Y1 Xi_ijh (eq. 40, sigma_33), a sum of positive "
            f"semidefinite terms for every Y1, Y2 > 0; a negative definite matrix cannot "
            f"have a positive semidefinite diagonal block, so no Y1, Y2, L_j satisfy (31) "
            f"for this model, which has m = {m} input(s)."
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


def detectability_findings(aug: AugmentedModel, beta: float,
                           vertices: np.ndarray | None = None) -> list[str]:
    """Modes of each (Qt_j, Tt_j) with |z| >= beta that no gain can move (PBH).

    With ``vertices`` (``meanvalue``), of each ``(Qt(s_v), Tt_j)`` instead.
    """
    out = []
    if vertices is None:
        pairs = [(f"rule {j + 1}: (Qt_j, Tt_j)", aug.Qt[j], aug.Tt[j]) for j in range(aug.q)]
    else:
        pairs = [(f"vertex {v + 1}, rule {j + 1}: (Qt(s_v), Tt_j)", V, aug.Tt[j])
                 for v, V in enumerate(vertices) for j in range(aug.q)]
    for label, F, H in pairs:
        stuck = unobservable_modes(F, H, beta)
        if stuck:
            out.append(
                f"{label} has unobservable mode(s) "
                f"{', '.join(f'{complex(z):.4g}' for z in stuck)} with |z| >= beta = {beta:g}; "
                "no gain W_j can give decay rate beta"
            )
    return out


def common_lyapunov_sentence(beta: float) -> str:
    """Where the obstruction lies when every pair is detectable but no point was found."""
    return (f"every pair (Qt_j, Tt_j) is detectable with rate beta = {beta:g} on its own, so "
            "the obstruction is the common Lyapunov matrix P shared by all rule pairs "
            "(j, h); try a larger beta or relaxation='tanaka-wang'")
