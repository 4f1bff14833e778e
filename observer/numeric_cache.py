"""Deterministic numerical results kept on disk by content: ``expm`` and the filter DARE.

A run of a scenario with the baselines needs two scipy routines, the matrix exponential
of the zero-order hold (:func:`cached_expm`) and the Kalman filter's Riccati equation
(:func:`cached_solve_discrete_are`), on the same few small matrices every time; scipy
itself is most of the cost (its import, not the arithmetic).  Each answer is stored in the
cache directory of :mod:`observer.cache_store` (``numeric/<key>.npz``) under the SHA-256
of the routine's name, :data:`NUMERIC_CODE_VERSION`, the inputs' exact bytes (with dtype
and shape), the versions of numpy and scipy and the machine's architecture: a hit returns
the very array scipy returned for those inputs, so a run reads it bit for bit; a miss (or
``TESTBED_NO_CACHE``, ``--no-cache``) imports scipy and computes it.

An error of the routine (a DARE with no stabilising solution) is raised as scipy raised
it and nothing is stored.
"""

from __future__ import annotations

import hashlib
import json
import platform
from collections.abc import Callable, Mapping

import numpy as np

from observer.cache_store import SynthesisCache, _resolve, distribution_version

__all__ = [
    "NUMERIC_CODE_VERSION",
    "cached_arrays",
    "cached_expm",
    "cached_solve_discrete_are",
    "numeric_key",
]

#: Bump when what an entry holds changes meaning: every entry written before is a miss.
NUMERIC_CODE_VERSION = 1
#: The distributions whose versions decide a numerical answer.
_LIBRARIES = ("numpy", "scipy")


def numeric_key(kind: str, arrays: Mapping[str, np.ndarray]) -> str:
    """SHA-256 of ``kind``, the arrays' exact bytes (dtype, shape), the library versions
    and the machine (:func:`platform.machine`)."""
    digest = hashlib.sha256()
    header = {"kind": kind, "numeric_code_version": NUMERIC_CODE_VERSION,
              "versions": {name: distribution_version(name) for name in _LIBRARIES},
              "machine": platform.machine(), "arrays": sorted(arrays)}
    digest.update(json.dumps(header, sort_keys=True).encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        digest.update(f"\0{name}:{a.dtype.str}:{a.shape}\0".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def cached_arrays(kind: str, arrays: Mapping[str, np.ndarray],
                  compute: Callable[[], Mapping[str, np.ndarray]],
                  cache: SynthesisCache | bool | None = None) -> dict[str, np.ndarray]:
    """The arrays ``compute()`` returns for the inputs ``arrays``, read from the cache when
    an entry of their key (:func:`numeric_key`) exists, else computed and stored.

    Parameters
    ----------
    kind : str
        The routine's name (a directory of its own is not needed: it is in the key).
    arrays : mapping of str to ndarray
        Every input of ``compute``.
    compute : callable
        ``() -> {name: ndarray}``, deterministic in ``arrays``.
    cache : SynthesisCache or bool, optional
        None or True: the default cache; False: none (``compute()`` every time).

    Returns
    -------
    dict of str to ndarray
    """
    store = _resolve(cache)
    key = numeric_key(kind, arrays)
    entry = store.get("numeric", key)
    if entry is not None and entry[1].get("kind") == kind:
        return entry[0]
    value = {name: np.asarray(a) for name, a in compute().items()}
    store.put("numeric", key, value, {"kind": kind})
    return value


def cached_expm(a: np.ndarray, cache: SynthesisCache | bool | None = None) -> np.ndarray:
    """``scipy.linalg.expm(a)`` through :func:`cached_arrays`."""
    a = np.asarray(a)

    def compute() -> dict[str, np.ndarray]:
        import scipy.linalg

        return {"expm": scipy.linalg.expm(a)}

    return cached_arrays("scipy.linalg.expm", {"a": a}, compute, cache)["expm"]


def cached_solve_discrete_are(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray,
                              cache: SynthesisCache | bool | None = None) -> np.ndarray:
    """``scipy.linalg.solve_discrete_are(a, b, q, r)`` through :func:`cached_arrays` (its
    ``ValueError`` or ``LinAlgError`` raised as scipy raised it, nothing stored)."""
    inputs = {"a": np.asarray(a), "b": np.asarray(b), "q": np.asarray(q), "r": np.asarray(r)}

    def compute() -> dict[str, np.ndarray]:
        import scipy.linalg

        return {"x": scipy.linalg.solve_discrete_are(*inputs.values())}

    return cached_arrays("scipy.linalg.solve_discrete_are", inputs, compute, cache)["x"]
