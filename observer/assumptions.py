"""Assumption 1 of the paper, checked rule by rule, and detectability of the augmented pair.

Each check returns one :class:`RuleCheck` per rule, so that a failure names the rule and
the condition.  Rank decisions use singular values with a tolerance relative to the
matrix norm (``rank_tol * max(1, ||M||_2)``).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from observer.decomposition import AugmentedModel, ReducedModel, augment, decompose
from observer.exceptions import ArgumentTypeError, AssumptionError, ParameterError
from observer.model import DescriptorTSModel
from observer.validation import positive_number

__all__ = [
    "AssumptionReport",
    "RuleCheck",
    "check_assumptions",
    "check_augmented_detectability",
    "check_blending_exact",
    "check_detectability",
    "check_impulse_observability",
    "check_regularity",
    "unobservable_modes",
]

RANK_TOL = 1e-9


@dataclass(frozen=True)
class RuleCheck:
    """Outcome of one condition for one rule (rules are numbered from 1)."""

    rule: int
    condition: str
    ok: bool
    detail: str

    def __post_init__(self) -> None:
        # numpy comparisons give numpy.bool_, which json cannot write: store plain types
        if not isinstance(self.ok, bool | np.bool_):
            raise ArgumentTypeError(f"ok: expected a bool, got {self.ok!r:.40}")
        if isinstance(self.rule, bool) or not isinstance(self.rule, int | np.integer):
            raise ArgumentTypeError(f"rule: expected an integer, got {self.rule!r:.40}")
        if not (isinstance(self.condition, str) and isinstance(self.detail, str)):
            raise ArgumentTypeError("condition, detail: expected strings")
        object.__setattr__(self, "ok", bool(self.ok))
        object.__setattr__(self, "rule", int(self.rule))

    def __str__(self) -> str:
        mark = "ok" if self.ok else "FAILS"
        return f"rule {self.rule}: {self.condition} {mark} ({self.detail})"


@dataclass(frozen=True)
class AssumptionReport:
    """All rule checks; ``ok`` when every one holds."""

    checks: tuple[RuleCheck, ...]

    def __post_init__(self) -> None:
        if not (isinstance(self.checks, tuple | list)
                and all(isinstance(c, RuleCheck) for c in self.checks)):
            raise ArgumentTypeError("checks: expected RuleCheck entries")
        object.__setattr__(self, "checks", tuple(self.checks))

    @property
    def ok(self) -> bool:
        """True when every condition holds for every rule."""
        return all(c.ok for c in self.checks)

    @property
    def failures(self) -> tuple[RuleCheck, ...]:
        """The checks that fail."""
        return tuple(c for c in self.checks if not c.ok)

    def raise_if_failed(self) -> None:
        """Raise :class:`AssumptionError` naming the first failing rule and condition."""
        if not self.ok:
            raise AssumptionError("; ".join(str(c) for c in self.failures))

    def to_dict(self) -> dict:
        """JSON-serialisable form."""
        return {"ok": bool(self.ok), "checks": [asdict(c) for c in self.checks]}


def _model(value) -> DescriptorTSModel:
    if not isinstance(value, DescriptorTSModel):
        raise ArgumentTypeError(f"model: expected a DescriptorTSModel, got "
                                f"{type(value).__name__}")
    return value


def _aug(value) -> AugmentedModel:
    if not isinstance(value, AugmentedModel):
        raise ArgumentTypeError(f"aug: expected an AugmentedModel, got {type(value).__name__}")
    return value


def _rank(M: np.ndarray, tol: float = RANK_TOL) -> int:
    s = np.linalg.svd(M, compute_uv=False)
    if s.size == 0:
        return 0
    return int(np.sum(s > tol * max(1.0, s[0])))


def check_regularity(model: DescriptorTSModel, *, seed: int = 0) -> list[RuleCheck]:
    """``det(s E - A_i)`` is not identically zero (Assumption 1, first item).

    The determinant is a polynomial in ``s`` of degree at most ``n``; it is evaluated at
    ``n + 1`` random complex points, and the pencil is regular when any value is
    clearly non-zero (relative to the scale of ``|s| ||E|| + ||A||``).
    """
    model = _model(model)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ParameterError(f"seed: expected a non-negative integer, got {seed!r:.40}")
    rng = np.random.default_rng(seed)
    n = model.n
    points = rng.normal(size=n + 1) + 1j * rng.normal(size=n + 1)
    out = []
    for i, A in enumerate(model.A):
        vals = []
        for s in points:
            pencil = s * model.E - A
            sv = np.linalg.svd(pencil, compute_uv=False)
            vals.append(sv[-1] / max(sv[0], 1e-300))
        best = max(vals)
        ok = best > 1e-10
        out.append(
            RuleCheck(i + 1, "regularity of (E, A_i)", ok,
                      f"largest relative smallest singular value of sE - A_i at random s: "
                      f"{best:.2e}")
        )
    return out


def check_impulse_observability(model: DescriptorTSModel) -> list[RuleCheck]:
    """``rank [[E, 0], [A_i, E], [C_i, 0]] = n + rank E`` (Dai 1989, Thm. 2-3.4).

    In this class (``A22_i`` invertible, so every sub-model has index one and no impulsive
    modes) the condition always holds; it is reported for completeness, as Assumption 1
    lists it.
    """
    model = _model(model)
    n, r = model.n, model.r
    out = []
    for i in range(model.q):
        M = np.block(
            [
                [model.E, np.zeros((n, n))],
                [model.A[i], model.E],
                [model.C[i], np.zeros((model.p, n))],
            ]
        )
        rk = _rank(M)
        out.append(
            RuleCheck(i + 1, "impulse observability", rk == n + r,
                      f"rank {rk}, needs n + rank E = {n + r}")
        )
    return out


def unobservable_modes(F: np.ndarray, H: np.ndarray, threshold: float) -> list[complex]:
    """PBH test: the eigenvalues ``z`` of ``F`` with ``|z| >= threshold`` for which
    ``rank [z I - F; H] < n`` (no output injection through ``H`` can move them)."""
    n = F.shape[0]
    return [z for z in np.linalg.eigvals(F)
            if abs(z) >= threshold and _rank(np.vstack([z * np.eye(n) - F,
                                                        H.astype(complex)])) < n]


def _pbh_unstable_modes(F: np.ndarray, H: np.ndarray, threshold: float) -> tuple[bool, str]:
    """PBH test: every eigenvalue of F with |z| >= threshold is observable through H."""
    bad = unobservable_modes(F, H, threshold)
    if bad:
        txt = ", ".join(f"{complex(z):.4g}" for z in bad)
        return False, f"unobservable mode(s) with |z| >= {threshold:g}: {txt}"
    eig = np.linalg.eigvals(F)
    rho = float(np.max(np.abs(eig))) if eig.size else 0.0
    return True, f"every mode with |z| >= {threshold:g} observable; spectral radius {rho:.4g}"


def check_detectability(model: DescriptorTSModel, *, threshold: float = 1.0) -> list[RuleCheck]:
    """Detectability of each sub-model (Assumption 1).

    With ``A22_i`` invertible the finite modes of ``(E, A_i)`` are the eigenvalues of
    ``Q_i`` (eq. 10), and the sub-model is detectable when every mode with
    ``|z| >= threshold`` passes the PBH test on ``(Q_i, T_i)``, equivalently
    ``rank [z E - A_i; C_i] = n``.
    """
    threshold = positive_number("threshold", threshold)
    return _reduced_detectability(decompose(_model(model)), threshold)


def _reduced_detectability(reduced: ReducedModel, threshold: float) -> list[RuleCheck]:
    """:func:`check_detectability` on the model's reduction (eq. 10), computed once."""
    out = []
    for i in range(reduced.Q.shape[0]):
        ok, detail = _pbh_unstable_modes(reduced.Q[i], reduced.T[i], threshold)
        out.append(RuleCheck(i + 1, "detectability of (E, A_i, C_i)", ok, detail))
    return out


def check_augmented_detectability(
    aug: AugmentedModel, *, threshold: float = 1.0
) -> list[RuleCheck]:
    """Detectability of ``(Qt_i, Tt_i)`` (eq. 16): needed for the fault estimates.

    Each fault adds an eigenvalue 1 to ``Qt_i``; it must be visible at the outputs,
    which asks (among others) that ``p >= n_f`` in general.
    """
    aug, threshold = _aug(aug), positive_number("threshold", threshold)
    out = []
    for i in range(aug.q):
        ok, detail = _pbh_unstable_modes(aug.Qt[i], aug.Tt[i], threshold)
        out.append(RuleCheck(i + 1, "detectability of the augmented pair (Qt_i, Tt_i)", ok,
                             detail))
    return out


def check_blending_exact(model: DescriptorTSModel, *, rtol: float = 1e-12) -> list[RuleCheck]:
    """Whether the reduced fuzzy model (13) is exact for the descriptor model (1).

    Eq. (13) blends the per-rule eliminations, ``Z2 = sum_i mu_i M_i Z1`` with
    ``M_i = -A22_i^-1 A21_i``, whereas the algebraic rows of (1) blend first:
    ``Z2 = -(sum mu A22)^-1 (sum mu A21) Z1``.  The two agree for all weights when
    ``A12``, ``A22`` and ``C2`` are the same in every rule (as for the robot:
    ``A22 = -T I``, ``C2 = 0``); otherwise (13) is only an approximation of (1) between
    the vertices.  One check per rule, comparing it with rule 1.
    """
    model, rtol = _model(model), positive_number("rtol", rtol)
    r = model.r
    out = []
    for i in range(model.q):
        parts = {
            "A12": (model.A[i, :r, r:], model.A[0, :r, r:]),
            "A22": (model.A[i, r:, r:], model.A[0, r:, r:]),
            "C2": (model.C[i, :, r:], model.C[0, :, r:]),
        }
        differ = [name for name, (a, b) in parts.items()
                  if not np.allclose(a, b, rtol=rtol, atol=rtol * max(1.0, np.abs(b).max()))]
        ok = not differ
        detail = ("A12, A22, C2 common to all rules: eq. (13) is exact" if ok else
                  f"{', '.join(differ)} differ from rule 1: eq. (13) blends the per-rule "
                  "eliminations and only approximates eq. (1) between the vertices")
        out.append(RuleCheck(i + 1, "exact blending of the reduced model (13)", ok, detail))
    return out


def check_assumptions(model: DescriptorTSModel) -> AssumptionReport:
    """All of Assumption 1, augmented detectability and exact blending, for every rule.

    Raises
    ------
    ArgumentTypeError
        ``model`` is no :class:`~observer.model.DescriptorTSModel`.
    """
    model = _model(model)
    reduced = decompose(model)  # once: detectability of (Q, T) and of (Qt, Tt)
    checks = (
        check_regularity(model)
        + check_impulse_observability(model)
        + _reduced_detectability(reduced, 1.0)
        + check_augmented_detectability(augment(reduced))
        + check_blending_exact(model)
    )
    return AssumptionReport(tuple(checks))
