"""A content-keyed on-disk cache of synthesis results and certificates (plain Python, numpy).

An entry is keyed by the SHA-256 of everything its answer depends on
(:mod:`observer.cache_keys`): the model matrices
(their exact bytes, dtype and shape), the method and every setting, the solver's name
and version (and SCS's, the fallback), cvxpy's version, :data:`LMI_CODE_VERSION` and a
digest of the LMI code's source.  Its value is one ``.npz`` file: the arrays of the
result plus its scalars as a JSON document (``__meta__``); nothing is pickled, and it is
read with ``allow_pickle=False``.

The storage (atomic writes, what counts as a miss, the location ``$TESTBED_CACHE_DIR``,
and ``TESTBED_NO_CACHE=1`` or ``SynthesisCache(enabled=False)``, the CLI's ``--no-cache``)
is described once, in :mod:`observer.cache_store`, which it shares with
:mod:`observer.numeric_cache`.

Typical use::

    from observer.cache import cached_synthesize
    result = cached_synthesize(aug, "decay", 0.9)            # solves once, then reads
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from observer.cache_keys import (
    LMI_CODE_VERSION,
    file_digest,
    key_of,
    model_arrays,
    solver_versions,
)
from observer.cache_store import SynthesisCache, _resolve, cache_directory, default_cache
from observer.certify import Certificate, certified_decay
from observer.decomposition import AugmentedModel
from observer.synthesis import SynthesisResult, _validate, synthesize

__all__ = [
    "LMI_CODE_VERSION",
    "SynthesisCache",
    "cache_directory",
    "cached",
    "cached_certified_decay",
    "cached_synthesize",
    "default_cache",
    "file_digest",
    "key_of",
    "solver_versions",
]

def _plain(value: Any) -> Any:
    """JSON-ready Python values (numpy scalars as Python's, tuples as lists)."""
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


def encode(result: SynthesisResult | Certificate) -> tuple[dict[str, np.ndarray], dict]:
    """A result's arrays (a dict of arrays as ``name.key``) and its other fields."""
    arrays, fields_, dicts = {}, {}, []
    for name in result.__dataclass_fields__:
        value = getattr(result, name)
        if isinstance(value, np.ndarray):
            arrays[name] = value
        elif isinstance(value, dict):
            dicts.append(name)
            arrays.update({f"{name}.{k}": np.asarray(v) for k, v in value.items()})
        else:
            fields_[name] = _plain(value)
    return arrays, {"type": type(result).__name__, "fields": fields_, "dicts": dicts}


def decode(cls: type, arrays: Mapping[str, np.ndarray], meta: dict):
    """The inverse of :func:`encode` (KeyError / TypeError on an entry of another shape)."""
    if meta["type"] != cls.__name__:
        raise TypeError(f"entry holds a {meta['type']}, not a {cls.__name__}")
    kwargs = dict(meta["fields"])
    for name in meta["dicts"]:
        kwargs[name] = {k.split(".", 1)[1]: v for k, v in arrays.items()
                        if k.startswith(name + ".")}
    kwargs.update({k: v for k, v in arrays.items() if "." not in k})
    return cls(**kwargs)


def cached(kind: str, arrays: Mapping[str, np.ndarray | None], settings: Mapping[str, Any],
           compute: Callable[[], Any], cls: type = Certificate,
           cache: SynthesisCache | bool | None = None):
    """The cached ``cls`` (a :class:`Certificate` or :class:`SynthesisResult`) computed from
    ``arrays`` and ``settings``, or ``compute()`` stored under their key (:func:`key_of`).

    For callers whose computation the key describes completely, e.g.
    :func:`testbed.robot.certificates.certificate_summary`'s region searches (whose settings
    name the vertex function and the digest of its source).
    """
    return _memo(_resolve(cache), kind, key_of(kind, arrays, settings), cls, compute)


def _memo(cache: SynthesisCache, kind: str, key: str, cls: type, compute: Callable[[], Any]):
    """The cached value of ``key``, or ``compute()`` stored under it."""
    value = cache.get(kind, key, functools.partial(decode, cls))
    if value is not None:
        return value
    value = compute()
    cache.put(kind, key, *encode(value))
    return value


# ---------------------------------------------------------------------------- wrappers
def cached_synthesize(aug: AugmentedModel, method: str = "decay", beta: float = 0.9, *,
                      cache: SynthesisCache | bool | None = None, margin: float = 1e-4,
                      relaxation: str = "none", solver: str = "CLARABEL",
                      lipschitz_constant: float | None = None,
                      vertices: np.ndarray | None = None,
                      plant: Mapping[str, np.ndarray] | None = None,
                      residual: bool = False, options: Mapping | None = None
                      ) -> SynthesisResult:
    """:func:`observer.synthesize` through the cache: an entry with the same key is read
    (no LMI is solved), otherwise the synthesis runs and is stored.

    Parameters
    ----------
    aug, method, beta, margin, relaxation, solver, lipschitz_constant, vertices, plant,
    residual, options
        As for :func:`observer.synthesize` (checked the same way, before the look-up;
        ``options``, of ``separation`` and ``kalman_gains``, enter the key value by value).
    cache : SynthesisCache or bool, optional
        The cache to use; None or True: :func:`default_cache`; False: none (a plain
        :func:`observer.synthesize`).

    Returns
    -------
    SynthesisResult
        Equal, field for field and array for array, to the one first computed for the key
        (its ``*_time_s`` are those of that computation).
    """
    args, margin, solver = _validate(aug, method, beta, margin, relaxation, solver,
                                     lipschitz_constant, vertices, plant)
    plant_arrays = {f"plant.{k}": v for k, v in (args.plant or {}).items()}
    settings = {"method": args.method, "beta": args.beta, "margin": margin,
                "relaxation": args.relaxation, "solver": solver,
                "lipschitz_constant": args.lipschitz_constant, "residual": bool(residual),
                "r": aug.r, "n_f": aug.n_f, "plant": args.plant is not None,
                **{f"version.{k}": v for k, v in solver_versions(solver).items()}}
    key = key_of("synthesis", {**model_arrays(aug), "vertices": args.vertices,
                               **plant_arrays, **_option_arrays(options)}, settings)
    return _memo(_resolve(cache), "synthesis", key, SynthesisResult, lambda: synthesize(
        aug, args.method, args.beta, margin=margin, relaxation=args.relaxation,
        solver=solver, lipschitz_constant=args.lipschitz_constant, vertices=args.vertices,
        plant=args.plant, residual=residual, options=options))


def _option_arrays(options: Mapping | None) -> dict[str, np.ndarray | None]:
    """Each option as an array of floats (its exact bytes enter the key); the presence of
    options at all is a key of its own."""
    if options is None:
        return {}
    if not isinstance(options, Mapping):  # a SeparationWeights or KalmanNoise
        options = {k: getattr(options, k) for k in options.__dataclass_fields__}
    return {"options": np.zeros(0), **{f"options.{k}": None if v is None else
                                       np.asarray(v, dtype=float)
                                       for k, v in options.items()}}


def cached_certified_decay(aug: AugmentedModel, gains: np.ndarray, vertices: np.ndarray, *,
                           region: float | None = None, margin: float = 1e-4,
                           tol: float = 1e-3, cache: SynthesisCache | bool | None = None
                           ) -> Certificate:
    """:func:`observer.certify.certified_decay` through the cache (key: the model, the
    gains and vertices' exact bytes, ``region``, ``margin``, ``tol``, Clarabel's version).

    Parameters
    ----------
    aug, gains, vertices, region, margin, tol
        As for :func:`observer.certify.certified_decay` (checked before the look-up).
    cache : SynthesisCache or bool, optional
        As for :func:`cached_synthesize`.

    Returns
    -------
    Certificate
    """
    from observer.certify import _checked_options, _validated

    gains, vertices = _validated(aug, gains, vertices)
    margin, tol = _checked_options(margin, tol)
    settings = {"region": region, "margin": margin, "tol": tol, "r": aug.r, "n_f": aug.n_f,
                **{f"version.{k}": v for k, v in solver_versions("CLARABEL").items()}}
    key = key_of("certified_decay", {**model_arrays(aug), "gains": gains,
                                     "vertices": vertices}, settings)
    return _memo(_resolve(cache), "certificate", key, Certificate, lambda: certified_decay(
        aug, gains, vertices, region=region, margin=margin, tol=tol))
