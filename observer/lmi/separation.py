"""Fault separation: decay ``b`` plus small H2 gains from each fault's change to the *other*
faults' estimation errors, from sensor noise to the fault errors, and (speed) from each
fault's change to its own error after a time weighting (docs/method.md section 12).

The faults are piecewise constant, ``f[k+1] = f[k] + d_k`` with ``d_k`` non-zero only at a
change, and the outputs carry noise ``v``.  With ``e = X1_hat - X1`` (eq. 18-28, premise
known) the error obeys

    e+ = psi_jh e - G_f d_k + W_j v,      psi_jh = Qt_j - W_j Tt_h,   G_f = [0; I_nf]

(``G_f`` puts the increments on the fault entries of ``X1``).  Each *channel* ``c`` takes
one input direction ``B_c`` (a fault's increment, or the noise) to an output ``C_c e``
(the other faults' errors, its own error, or every fault error).  The channel's
dissipation inequality ``V_c(e+) <= r_c^2 V_c(e) - |C_c e|^2`` with ``V_c = e' P_c e``
gives, from the change on (the error before it having decayed), ``sum_k r_c^-2k |C_c e_k|^2
<= B_c' P_c B_c``: an H2 bound that also bounds the peak.  With a common slack ``G`` (de
Oliveira, Geromel and Bernussou 2002) each channel keeps its *own* ``P_c``:

    [[r_c^2 P_c - C_c' C_c, (G psi)'], [G psi, G + G' - P_c]] > 0,   G psi = G Qt_j - F_j Tt_h

and the decay ``[[b^2 P, (G psi)'], [G psi, G + G' - P]] > 0``; ``F_j = G W_j``.  Because
``G + G' - P <= G P^-1 G'``, each implies the plain form ``[[r^2 P - C'C, (P psi)'],
[P psi, P]] >= 0`` at the same ``P`` (the certificate that is checked).  Noise: ``E|Cz
e|^2 <= trace Z`` when also ``[[Z, (F_j Rh)'], [F_j Rh, G + G' - P_v]] > 0``.

This module holds the channels and both block sets; :mod:`observer.lmi.separation_solve`
solves and verifies them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from observer.decomposition import AugmentedModel
from observer.exceptions import ParameterError
from observer.lmi.core import BlockIndex, LmiFamily, Var, block_matrix
from observer.lmi.decay import contraction

__all__ = [
    "FAMILY",
    "REFINE_FAMILY",
    "SYNTHESIS_FAMILY",
    "Channel",
    "SeparationWeights",
    "certificate_blocks",
    "channels",
    "parts",
    "plant_count",
    "synthesis_blocks",
]


@dataclass(frozen=True)
class SeparationWeights:
    """How much each part of the objective counts (all dimensionless, see ``fault_scale``).

    The objective is ``sum_i cross_i g_cross,i^2 + speed sum_i g_own,i^2 + noise g_noise^2``.

    Attributes
    ----------
    cross : float or tuple of float
        Weight of each fault's cross channel (its change to the other faults' errors), one
        value for every fault or one per fault (``fa`` then ``fs`` for the robot).
    speed : float
        Weight of the direct channels (each fault's change to its own error, time weighted
        by ``rate``); 0 leaves the speed to the decay ``b`` alone.
    rate : float or None
        ``r`` of the direct channels, ``0 < r <= 1``: their bound is
        ``|e_i,k| <= g_own,i r^k |d_i|``.  None: ``b``.
    noise : float
        Weight of the noise channel (``sum_k E|fault error_k|^2`` per sample, white noise
        of std ``noise_std``); 0: no noise channel.
    fault_scale : tuple of float or None
        Unit of each fault: errors and increments are counted in these units (e.g. the
        expected step sizes), so the weights are dimensionless.  None: 1 (SI).
    noise_std : tuple of float or None
        Std of each output's noise (the channel's input ``Rh = diag(noise_std)``).
        None: 1.
    refine : int
        At most this many refinement solves after the first (each keeps every
        certificate and does not increase the objective; docs/method.md section 12).
    """

    cross: float | tuple[float, ...] = 1.0
    speed: float = 0.0
    rate: float | None = None
    noise: float = 0.0
    fault_scale: tuple[float, ...] | None = None
    noise_std: tuple[float, ...] | None = None
    refine: int = 8

    @classmethod
    def from_mapping(cls, values: Mapping | SeparationWeights | None) -> SeparationWeights:
        """Weights from a mapping of the field names (None: the defaults); checked."""
        if values is None:
            return cls()
        if isinstance(values, SeparationWeights):
            return values
        if not isinstance(values, Mapping) or set(values) - set(cls.__dataclass_fields__):
            extra = sorted(set(values) - set(cls.__dataclass_fields__)) \
                if isinstance(values, Mapping) else type(values).__name__
            raise ParameterError(f"weights: unknown separation weights {extra}; use "
                                 f"{', '.join(cls.__dataclass_fields__)}")
        fields = {k: tuple(v) if isinstance(v, (list, np.ndarray)) else v
                  for k, v in values.items()}
        return cls(**fields)

    def checked(self, aug: AugmentedModel, beta: float) -> SeparationWeights:
        """Every weight finite and non-negative, shapes of the model; ``ParameterError``."""
        cross = _numbers("cross", self.cross)
        cross = np.broadcast_to(cross, (aug.n_f,)) if cross.ndim == 0 else cross
        scale = np.ones(aug.n_f) if self.fault_scale is None else _numbers(
            "fault_scale", self.fault_scale)
        std = np.ones(aug.p) if self.noise_std is None else _numbers("noise_std",
                                                                      self.noise_std)
        rate = float(beta) if self.rate is None else float(_numbers("rate", self.rate))
        speed, noise = (float(_numbers(n, getattr(self, n))) for n in ("speed", "noise"))
        _require(cross.shape == (aug.n_f,), "cross", f"one weight or {aug.n_f}")
        _require(scale.shape == (aug.n_f,), "fault_scale", f"{aug.n_f} positive units")
        _require(std.shape == (aug.p,), "noise_std", f"{aug.p} positive stds")
        for name, val in (("cross", cross), ("speed", speed), ("noise", noise)):
            _require(np.all(np.isfinite(val)) and np.all(np.asarray(val) >= 0), name,
                     "finite, >= 0")
        _require(np.all(scale > 0) and np.all(np.isfinite(scale)), "fault_scale", "> 0")
        _require(np.all(std > 0) and np.all(np.isfinite(std)), "noise_std", "> 0")
        _require(0.0 < rate <= 1.0, "rate", "in (0, 1]")
        _require(aug.n_f >= 1, "model", "at least one fault")
        _require(isinstance(self.refine, int | np.integer) and not isinstance(
            self.refine, bool) and 0 <= self.refine <= 100, "refine", "an integer in [0, 100]")
        return SeparationWeights(tuple(float(c) for c in cross), speed, rate, noise,
                                 tuple(float(x) for x in scale),
                                 tuple(float(x) for x in std), int(self.refine))


def _numbers(name: str, value) -> np.ndarray:
    """``value`` as a real float array (a scalar or a vector); ``ParameterError``."""
    try:
        out = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"weights.{name}: expected a number or numbers, got "
                             f"{value!r:.40}") from None
    if out.ndim > 1:
        raise ParameterError(f"weights.{name}: expected a number or a vector, got shape "
                             f"{out.shape}")
    return out


def _require(ok: bool, name: str, what: str) -> None:
    if not ok:
        raise ParameterError(f"weights.{name}: must be {what}")


@dataclass(frozen=True)
class Channel:
    """One H2 channel: input ``B`` (n1, nw), output ``C`` (nz, n1), time weight ``rate``.

    ``kind`` is ``"cross"``, ``"own"`` or ``"noise"``; ``fault`` the fault whose change is
    the input (None for noise); ``weight`` its weight in the objective.
    """

    name: str
    kind: str
    fault: int | None
    B: np.ndarray
    C: np.ndarray
    rate: float
    weight: float


def channels(aug: AugmentedModel, weights: SeparationWeights) -> list[Channel]:
    """The channels with a positive weight (``weights`` already :meth:`checked`).

    Fault ``i`` sits in entry ``r + i`` of ``X1`` (eq. 14); its change enters as
    ``-G_f d`` (only its sign is dropped: the bounds are quadratic).
    """
    n1, r, nf = aug.n1, aug.r, aug.n_f
    scale = np.asarray(weights.fault_scale)
    E = np.eye(n1)
    faults_out = E[r:] / scale[:, None]
    out = []
    for i in range(nf):
        B = E[:, [r + i]] * scale[i]
        others = [k for k in range(nf) if k != i]
        if others and weights.cross[i] > 0:
            out.append(Channel(f"cross_{i}", "cross", i, B, faults_out[others], 1.0,
                               float(weights.cross[i])))
        if weights.speed > 0:
            out.append(Channel(f"own_{i}", "own", i, B, faults_out[[i]], weights.rate,
                               float(weights.speed)))
    if weights.noise > 0:
        out.append(Channel("noise", "noise", None, np.diag(weights.noise_std), faults_out,
                           1.0, float(weights.noise)))
    return out


def parts(data: Mapping) -> list[tuple[str, Channel | None]]:
    """The block kinds: the decay, each channel, and the noise channel's input block."""
    out: list[tuple[str, Channel | None]] = [("decay", None)]
    for c in data["channels"]:
        out.append(("channel", c))
        if c.kind == "noise":
            out.append(("noise_input", c))
    return out


def plant_count(aug: AugmentedModel, data: Mapping) -> int:
    """``outer``: each block kind (:func:`parts`) at each plant matrix: ``A = Qt_j``
    (premise known, as ``decay``) and each stated vertex ``Qt(s_v)`` (mean-value region,
    as ``meanvalue``); ``i = kind * n_plants + plant``."""
    return len(parts(data)) * _n_plants(data)


def _n_plants(data: Mapping) -> int:
    vertices = data.get("vertices")
    return 1 + (0 if vertices is None else int(np.shape(vertices)[0]))


def plant_matrices(aug: AugmentedModel, data: Mapping, idx: BlockIndex) -> np.ndarray:
    """``A`` of each index triple: ``Qt_j`` for plant 0, the vertex ``plant - 1`` otherwise."""
    ii, jj, _ = idx
    plant = ii % _n_plants(data)
    A = aug.Qt[jj].copy()
    if np.any(plant > 0):
        A[plant > 0] = np.asarray(data["vertices"])[plant[plant > 0] - 1]
    return A


def _dilated(top: np.ndarray, GA: np.ndarray, S: np.ndarray) -> np.ndarray:
    """``-[[top, GA'], [GA, S]]`` (negative-definite convention of every family)."""
    K = GA.shape[0]
    return -block_matrix([[np.broadcast_to(top, (K,) + top.shape), np.swapaxes(GA, 1, 2)],
                          [GA, np.broadcast_to(S, (K,) + S.shape)]])


def _padded(blocks: np.ndarray, size: int) -> np.ndarray:
    """``diag(block, -I)`` up to ``size``: the same eigenvalues plus ``-1`` (exact)."""
    K, s, _ = blocks.shape
    if s == size:
        return blocks
    out = np.zeros((K, size, size))
    out[:, :s, :s] = blocks
    out[:, s:, s:] = -np.eye(size - s)
    return out


def _by_part(aug: AugmentedModel, idx: BlockIndex, data: Mapping, one_part) -> np.ndarray:
    """``one_part(kind, channel, mask)`` for the triples of each block kind, in index order."""
    kinds = parts(data)
    kind_of = idx[0] // _n_plants(data)
    size = block_size(aug)
    out = np.empty((idx[0].size, size, size))
    for k, (kind, channel) in enumerate(kinds):
        mask = kind_of == k
        if mask.any():
            out[mask] = _padded(one_part(kind, channel, mask), size)
    return out


def block_size(aug: AugmentedModel) -> int:
    """``n1 + max(n1, p)``: every block is padded to it (the noise input block is
    ``p + n1``, the others ``2 n1``)."""
    return aug.n1 + max(aug.n1, aug.p)


def synthesis_variables(aug: AugmentedModel, data: Mapping) -> list[Var]:
    """``G`` (full), ``F_j = G W_j``, the decay ``P``, one ``P_c`` per channel, ``Z``."""
    n1 = aug.n1
    out = [Var("G", (n1, n1), False), Var("F", (aug.q, n1, aug.p), False),
           Var("P", (n1, n1), True)]
    out += [Var(f"P_{c.name}", (n1, n1), True) for c in data["channels"]]
    if any(c.kind == "noise" for c in data["channels"]):
        out.append(Var("Z", (aug.p, aug.p), True))
    return out


def synthesis_blocks(aug: AugmentedModel, beta: float, v: Mapping, idx: BlockIndex,
                     data: Mapping) -> np.ndarray:
    """The dilated blocks (negative form) for the index triples: the decay, each channel,
    and the noise channel's input block (each padded to :func:`block_size`)."""
    _, jj, hh = idx
    G = v["G"]
    GA = G @ plant_matrices(aug, data, idx) - v["F"][jj] @ aug.Tt[hh]
    GG = G + G.T

    def one_part(kind: str, c: Channel | None, mask: np.ndarray) -> np.ndarray:
        if kind == "decay":
            return _dilated(beta**2 * v["P"], GA[mask], GG - v["P"])
        P = v[f"P_{c.name}"]
        if kind == "channel":
            return _dilated(c.rate**2 * P - c.C.T @ c.C, GA[mask], GG - P)
        return _dilated(v["Z"], v["F"][jj[mask]] @ c.B, GG - P)

    return _by_part(aug, idx, data, one_part)


def refine_variables(aug: AugmentedModel, data: Mapping) -> list[Var]:
    """``W`` itself, the decay ``P``, one ``P_c`` per channel, ``Z`` (slacks fixed)."""
    n1 = aug.n1
    out = [Var("W", (aug.q, n1, aug.p), False), Var("P", (n1, n1), True)]
    out += [Var(f"P_{c.name}", (n1, n1), True) for c in data["channels"]]
    if any(c.kind == "noise" for c in data["channels"]):
        out.append(Var("Z", (aug.p, aug.p), True))
    return out


def refine_blocks(aug: AugmentedModel, beta: float, v: Mapping, idx: BlockIndex,
                  data: Mapping) -> np.ndarray:
    """The dilated blocks with one *fixed* slack per matrix (``data["slack"][name]``, the
    previous point's ``P`` or ``P_c``) and the gains ``W`` free: affine in ``(W, P, P_c)``,
    and satisfied by the previous point (there the slack equals the matrix).

    Scaled (``data["scale"][name] = s``, ``data["shift"][name] = m``, defaults 1 and 0):
    each part is divided by its matrix's scale ``s``, its variable is ``P / s`` (``Z / s``
    for the noise), and ``m I`` is added, so that ``block <= 0`` asks the unscaled block
    ``<= -m s I``: every part has entries of order one and keeps its own margin."""
    _, jj, hh = idx
    psi = plant_matrices(aug, data, idx) - v["W"][jj] @ aug.Tt[hh]
    slack, scale, shift = data["slack"], data.get("scale", {}), data.get("shift", {})
    eye = np.eye(block_size(aug))

    def one_part(kind: str, c: Channel | None, mask: np.ndarray) -> np.ndarray:
        name = "P" if kind == "decay" else f"P_{c.name}"
        s = scale.get(name, 1.0)
        G, P = slack[name] / s, v[name]
        if kind == "decay":
            out = _dilated(beta**2 * P, G @ psi[mask], G + G.T - P)
        elif kind == "channel":
            out = _dilated(c.rate**2 * P - c.C.T @ c.C / s, G @ psi[mask], G + G.T - P)
        else:
            out = _dilated(v["Z"], G @ v["W"][jj[mask]] @ c.B, G + G.T - P)
        out = _padded(out, eye.shape[0])
        return out + shift.get(name, 0.0) * eye

    return _by_part(aug, idx, data, one_part)


REFINE_FAMILY = LmiFamily("separation-refine", refine_variables, refine_blocks, plant_count,
                          lyapunov=("P",), collapse_h=True)
"""One refinement step (slacks fixed, gains free); not a registry method."""


SYNTHESIS_FAMILY = LmiFamily("separation-synthesis", synthesis_variables, synthesis_blocks,
                             plant_count, lyapunov=("P",), collapse_h=True)
"""The dilated LMI the solver sees (``G``, ``F`` free); not a registry method."""


def certificate_variables(aug: AugmentedModel, data: Mapping) -> list[Var]:
    """``P >= I`` and ``L = P W`` of the decay certificate, one ``P_c`` per channel, ``Z``."""
    n1 = aug.n1
    out = [Var("P", (n1, n1), True), Var("L", (aug.q, n1, aug.p), False)]
    out += [Var(f"P_{c.name}", (n1, n1), True) for c in data["channels"]]
    if any(c.kind == "noise" for c in data["channels"]):
        out.append(Var("Z", (aug.p, aug.p), True))
    return out


def certificate_blocks(aug: AugmentedModel, beta: float, v: Mapping, idx: BlockIndex,
                       data: Mapping) -> np.ndarray:
    """The inequalities of the proof at given ``P, L`` (``W = P^-1 L``), ``P_c`` and ``Z``
    (negative form, padded): the decay blocks of ``decay`` / ``meanvalue`` at ``P``, each
    channel's dissipation inequality ``-(r^2 P_c - psi' P_c psi - C'C)`` and the noise
    bound ``-(Z - Rh' W_j' P_v W_j Rh)``.  Evaluation only (quadratic in the decisions)."""
    _, jj, hh = idx
    W = np.linalg.solve(v["P"], v["L"])
    psi = plant_matrices(aug, data, idx) - W[jj] @ aug.Tt[hh]

    def one_part(kind: str, c: Channel | None, mask: np.ndarray) -> np.ndarray:
        if kind == "decay":
            return contraction(v["P"] @ psi[mask], v["P"], beta)
        P = v[f"P_{c.name}"]
        if kind == "channel":
            A = psi[mask]
            return np.swapaxes(A, 1, 2) @ P @ A - c.rate**2 * P + c.C.T @ c.C
        WB = W[jj[mask]] @ c.B
        return np.swapaxes(WB, 1, 2) @ P @ WB - v["Z"]

    return _by_part(aug, idx, data, one_part)


FAMILY = LmiFamily("separation", certificate_variables, certificate_blocks, plant_count,
                   collapse_h=False)
"""The registry entry: the certificate of a ``separation`` design, assembled at its point
(:func:`observer.lmi.lmi_blocks`); solved by :mod:`observer.lmi.separation_solve`."""
