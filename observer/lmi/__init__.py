"""The LMI families of the observer synthesis, one module each, in one registry.

Each family (:class:`~observer.lmi.core.LmiFamily`) names its decision variables next to
its blocks.  :func:`lmi_blocks` assembles any family's blocks at given decision matrices;
the synthesis (:mod:`observer.synthesis`) builds its solver constraint and its
verification from the same function.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping

import numpy as np

from observer.decomposition import AugmentedModel
from observer.exceptions import ArgumentTypeError, ParameterError
from observer.lmi.core import LmiFamily, assemble, index_grid
from observer.validation import real_array
from observer.vocabulary import METHODS

__all__ = ["DRIVERS", "FAMILIES", "family", "lmi_blocks"]

#: Method name -> the module of its LMI family (the order of
#: :data:`observer.vocabulary.METHODS`), imported on first use (:func:`family`): a run
#: whose design comes from the cache needs none of them but ``decay`` and ``meanvalue``
#: (the certificate's), and the nine modules with their imports are a third of the LMI
#: code.  ``separation`` and ``kalman_gains`` are solved by their :data:`DRIVERS`; their
#: families assemble the certificate at a point (:func:`lmi_blocks`).
FAMILY_MODULES: dict[str, str] = {
    m: f"observer.lmi.{m}" for m in ("paper", "decay", "l2", "meanvalue", "robust",
                                     "lipschitz", "noise", "separation", "kalman_gains")
}
assert tuple(FAMILY_MODULES) == METHODS, "observer.vocabulary.METHODS and the registry disagree"


def family(method: str) -> LmiFamily:
    """The registered family of ``method`` (its module imported on first use);
    ``ParameterError`` naming the field otherwise."""
    try:
        module = FAMILY_MODULES[method]
    except KeyError:
        raise ParameterError(
            f"method: unknown LMI method {method!r}; choose from {', '.join(METHODS)}"
        ) from None
    fam = importlib.import_module(module).FAMILY
    assert fam.name == method, f"{module} registers {fam.name!r}, not {method!r}"
    return fam


def lmi_blocks(
    method: str,
    aug: AugmentedModel,
    beta: float,
    values: Mapping[str, np.ndarray],
    relaxation: str = "none",
    lipschitz_constant: float | None = None,
    vertices: np.ndarray | None = None,
    plant: Mapping[str, np.ndarray] | None = None,
    residual: bool = False,
    options: Mapping | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Assemble every LMI block of ``method`` at given decision matrices.

    Parameters
    ----------
    method : str
        One of :data:`observer.vocabulary.METHODS`.
    aug : AugmentedModel
        Eq. (16).
    beta : float
        Decay rate, ``0 < beta < 1`` (eq. 36).
    values : dict
        ``paper``: ``Y1, Y2`` (n1, n1), ``L`` (q, n1, p); ``decay``: ``P``, ``L``;
        ``l2``, ``noise``: ``P``, ``L``, ``kappa2`` (1, 1); ``lipschitz``: ``P``, ``L``,
        ``tau`` (1, 1); ``meanvalue``: ``P``, ``L``; ``robust``: ``P``, ``L``, ``kappa2``;
        ``kalman_gains``: ``P``, ``L``; ``separation``: ``P``, ``L``, one ``P_<channel>`` per
        channel of its weights (``options``) and ``Z`` with a noise channel.
    relaxation : {"none", "tanaka-wang"}
        ``"none"``: one block per (i, j, h) (paper, l2) or (j, h) (the others);
        ``"tanaka-wang"``: ``Gamma_jj`` and ``Gamma_jh + Gamma_hj`` for ``j < h``.
    lipschitz_constant : float, optional
        ``ell`` of the ``lipschitz`` family.
    vertices : ndarray (nv, n1, n1), optional
        ``Qt(s_v)`` of the ``meanvalue`` family (docs/method.md section 9).
    plant : dict of ndarray, optional
        ``Qt, Rt, Tt, U`` stacked over the plant's vertices, for ``robust``.
    residual : bool
        ``robust``: the residual's columns in the disturbance.
    options : mapping, optional
        ``separation``: its weights (:class:`observer.lmi.separation.SeparationWeights`),
        which name the channels.

    Returns
    -------
    blocks : ndarray, shape (K, s, s)
        Symmetric blocks; the LMI holds when each is negative definite.
    index : ndarray, shape (K, 3)
        The rule indices ``(i, j, h)`` (0-based) of each block (``i = 0`` for pairs; the
        vertex for ``meanvalue``).

    References
    ----------
    Eq. (28)-(31) and (38)-(42) of the paper; docs/method.md sections 6-7.
    """
    from observer.lmi.arguments import family_arguments  # imports this package's modules

    args = family_arguments(aug, method, beta, relaxation, lipschitz_constant, vertices,
                            plant)
    fam, beta, relaxation = family(args.method), args.beta, args.relaxation
    values = _checked_values(values)
    data = {"ell": args.lipschitz_constant, "vertices": args.vertices, "plant": args.plant,
            "residual": residual}
    if args.method == "separation":
        from observer.lmi import separation  # its family's own module, on first use

        weights = separation.SeparationWeights.from_mapping(options).checked(aug, beta)
        data["channels"] = separation.channels(aug, weights)
    index = index_grid(aug.q, relaxation, fam.outer(aug, data))
    try:
        blocks = assemble(fam, aug, beta, values, relaxation, data, index)
    except KeyError as exc:
        raise ParameterError(f"values: method {method!r} needs the decision matrix "
                             f"{exc.args[0]!r}") from None
    return blocks, np.stack(index, axis=1)


def _checked_values(values) -> dict[str, np.ndarray]:
    """The decision matrices as finite real arrays (a missing one: see ``lmi_blocks``)."""
    if not isinstance(values, Mapping):
        raise ArgumentTypeError(f"values: expected a mapping of decision matrices, got "
                                f"{type(values).__name__}")
    return {name: real_array(f"values[{name!r}]", v) for name, v in values.items()}


def __getattr__(name: str):
    """``FAMILIES`` (method name -> family, every family module imported) and ``DRIVERS``
    on first use: the drivers' solvers import :mod:`observer.certificate`, which imports
    this package (a cycle if it were imported here)."""
    if name == "FAMILIES":
        families = {method: family(method) for method in METHODS}
        globals()["FAMILIES"] = families  # one registry dict, as if built at import
        return families
    if name == "DRIVERS":
        from observer.lmi.drivers import DRIVERS

        return DRIVERS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
