"""Per-rule steady-state Kalman gains used as the T-S gains, certified afterwards
(``method = "kalman_gains"``, docs/method.md section 12).

For each rule ``j`` the augmented model ``X1+ = Qt_j X1 + w``, ``y = Tt_j X1 + v`` with
``E ww' = Q`` (process noise, the faults' random walks included) and ``E vv' = R`` gives
the predictor gain ``W_j = A_j S Tt_j' (Tt_j S Tt_j' + R)^-1`` of the discrete algebraic
Riccati equation (DARE).  With ``alpha < 1`` the DARE is solved for ``Qt_j / alpha``
(Anderson and Moore, *Optimal Filtering*, 1979, "prescribed degree of stability"):
then every eigenvalue of ``Qt_j - W_j Tt_j`` lies within ``alpha``.  The Kalman filter
has no certificate for the *blend* of rules, so the gains are checked afterwards by the
decay LMI in ``P`` alone (the ``decay`` blocks at ``L = P W``; on the stated vertices the
``meanvalue`` blocks), exactly as :func:`observer.certify.certified_decay` does.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from observer.decomposition import AugmentedModel
from observer.exceptions import ParameterError
from observer.lmi.core import BlockIndex, LmiFamily, Var, pairs_only
from observer.lmi.decay import contraction, lyapunov_and_gains

__all__ = ["FAMILY", "PSD_TOL", "KalmanNoise", "kalman_gains"]

#: A covariance counts as semidefinite down to ``-PSD_TOL`` times its largest eigenvalue
#: (rounding of a product ``G G'``), as definite above ``PSD_TOL`` times it.
PSD_TOL = 1e-12


@dataclass(frozen=True)
class KalmanNoise:
    """The covariances of the DARE.

    Attributes
    ----------
    process : ndarray (n1, n1)
        Per-sample covariance of the noise on ``X1`` (the faults' random-walk increments on
        its last ``n_f`` entries), positive semidefinite.
    measurement : ndarray (p, p)
        Covariance of the output noise, positive definite.
    alpha : float or None
        Prescribed degree of stability ``0 < alpha <= 1`` (None: 1, the plain filter).
    """

    process: np.ndarray
    measurement: np.ndarray
    alpha: float | None = None

    @classmethod
    def from_mapping(cls, aug: AugmentedModel, values) -> KalmanNoise:
        """Checked covariances from a mapping with keys ``process``, ``measurement`` and
        optionally ``alpha``; ``ParameterError`` naming the field otherwise."""
        if isinstance(values, KalmanNoise):
            values = {"process": values.process, "measurement": values.measurement,
                      "alpha": values.alpha}
        if not isinstance(values, Mapping) or not {"process", "measurement"} <= set(values) \
                or set(values) - {"process", "measurement", "alpha"}:
            raise ParameterError("options: method 'kalman_gains' needs a mapping with "
                                 "'process' (n1, n1), 'measurement' (p, p) and optionally "
                                 "'alpha'")
        Q = _covariance("process", values["process"], aug.n1, definite=False)
        R = _covariance("measurement", values["measurement"], aug.p, definite=True)
        alpha = values.get("alpha")
        if alpha is not None and not (np.isfinite(alpha) and 0.0 < float(alpha) <= 1.0):
            raise ParameterError(f"options.alpha: must lie in (0, 1], got {alpha!r}")
        return cls(Q, R, None if alpha is None else float(alpha))


def _covariance(name: str, value, size: int, *, definite: bool) -> np.ndarray:
    M = np.asarray(value, dtype=float)
    if M.shape != (size, size) or not np.all(np.isfinite(M)) or not np.allclose(M, M.T):
        raise ParameterError(f"options.{name}: needs a finite symmetric ({size}, {size}) "
                             f"matrix, got shape {M.shape}")
    ev = np.linalg.eigvalsh(M)
    low, tol = ev[0], PSD_TOL * max(float(np.abs(ev).max()), 1e-300)
    if low < -tol or (definite and low <= tol):
        raise ParameterError(f"options.{name}: must be positive {'' if definite else 'semi'}"
                             f"definite (smallest eigenvalue {low:.3g})")
    return M


def kalman_gains(aug: AugmentedModel, noise: KalmanNoise) -> np.ndarray:
    """``W_j`` (q, n1, p) of the DARE of each rule (module docstring).

    Raises
    ------
    ParameterError
        The DARE of a rule has no stabilising solution (a mode on or outside the circle
        of radius ``alpha`` that the outputs do not see or the noise does not excite).
    """
    import scipy.linalg  # here, not at import: a run without this method needs no scipy

    alpha = 1.0 if noise.alpha is None else noise.alpha
    gains = np.empty((aug.q, aug.n1, aug.p))
    for j in range(aug.q):
        A, C = aug.Qt[j] / alpha, aug.Tt[j]
        try:
            S = scipy.linalg.solve_discrete_are(A.T, C.T, noise.process, noise.measurement)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise ParameterError(f"options: the DARE of rule {j + 1} has no stabilising "
                                 f"solution at alpha = {alpha:g} ({exc})") from None
        gains[j] = alpha * (A @ S @ C.T @ np.linalg.inv(C @ S @ C.T + noise.measurement))
    return gains


def variables(aug: AugmentedModel, data: Mapping) -> list[Var]:
    """``P`` and ``L = P W`` as for ``decay`` (the certificate's values)."""
    return lyapunov_and_gains(aug, data)


def blocks(aug: AugmentedModel, beta: float, v: Mapping, idx: BlockIndex,
           data: Mapping) -> np.ndarray:
    """The decay blocks ``[[-b^2 P, (P psi)'], [P psi, -P]]`` at ``L = P W`` (``decay``)."""
    _, jj, hh = idx
    return contraction(v["P"] @ aug.Qt[jj] - v["L"][jj] @ aug.Tt[hh], v["P"], beta)


FAMILY = LmiFamily("kalman_gains", variables, blocks, pairs_only, collapse_h=False)
"""The registry entry: the decay certificate of the Kalman gains at ``(P, L = P W)``."""
