"""The keys of :mod:`observer.cache`: the SHA-256 of everything an answer depends on.

The model matrices (exact bytes, dtype and shape), the method and every setting (floats by
their exact hex form), the solver's, SCS's and cvxpy's versions, :data:`LMI_CODE_VERSION`
and a digest of the LMI code's source (:data:`LMI_SOURCES`).  Nothing here reads or
writes an entry (that is :mod:`observer.cache`).
"""

from __future__ import annotations

import functools
import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from observer.cache_store import distribution_version
from observer.decomposition import AugmentedModel

__all__ = ["LMI_CODE_VERSION", "LMI_SOURCES", "file_digest", "key_of", "model_arrays",
           "solver_versions"]

#: Bump when an LMI, its verification or what a result holds changes meaning: every entry
#: written before then is a miss.  (The digest of the LMI code's source, also in the key,
#: catches edits that forget it.)
LMI_CODE_VERSION = 1
#: Modules whose source decides an answer, relative to the ``observer`` package.
LMI_SOURCES = ("lmi", "synthesis.py", "synthesis_build.py", "synthesis_solve.py",
               "synthesis_verify.py", "synthesis_result.py", "certificate.py", "certify.py",
               "diagnosis.py")
_SOLVER_DISTRIBUTIONS = {"CLARABEL": "clarabel", "SCS": "scs", "MOSEK": "Mosek",
                         "CVXOPT": "cvxopt", "COPT": "coptpy", "SDPA": "sdpa-python"}


@functools.cache
def _source_digest() -> str:
    """SHA-256 of the LMI code's source files (``""`` where they cannot be read)."""
    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for name in LMI_SOURCES:
        entry = root / name
        for path in sorted(entry.glob("*.py")) if entry.is_dir() else [entry]:
            try:
                digest.update(path.name.encode() + b"\0" + path.read_bytes())
            except OSError:
                return ""
    return digest.hexdigest()


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes (``""`` when it cannot be read): for a key that must change
    with the source of a caller's computation."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return ""


def solver_versions(solver: str) -> dict[str, str | None]:
    """Versions of cvxpy, of ``solver`` and of SCS (the fallback), from package metadata
    (nothing is imported)."""
    names = {"cvxpy": "cvxpy", solver: _SOLVER_DISTRIBUTIONS.get(solver, solver.lower()),
             "SCS": "scs"}
    return {name: distribution_version(dist) for name, dist in names.items()}


def _scalar(value: Any) -> Any:
    """Settings as exact JSON: floats as their hex form, numpy scalars as Python's."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float):
        return {"float": value.hex()}
    return value


def key_of(kind: str, arrays: Mapping[str, np.ndarray | None], settings: Mapping[str, Any]
           ) -> str:
    """SHA-256 of ``kind``, the arrays' exact bytes (with dtype and shape) and the settings,
    with :data:`LMI_CODE_VERSION` and the source digest."""
    digest = hashlib.sha256()
    header = {"kind": kind, "lmi_code_version": LMI_CODE_VERSION, "source": _source_digest(),
              "settings": {k: _scalar(v) for k, v in sorted(settings.items())},
              "arrays": sorted(arrays)}
    digest.update(json.dumps(header, sort_keys=True).encode())
    for name in sorted(arrays):
        a = arrays[name]
        if a is None:
            digest.update(f"\0{name}:None".encode())
            continue
        a = np.ascontiguousarray(a)
        digest.update(f"\0{name}:{a.dtype.str}:{a.shape}\0".encode())
        digest.update(a.tobytes())
    return digest.hexdigest()


def model_arrays(aug: AugmentedModel) -> dict[str, np.ndarray]:
    """The augmented model's matrices (eq. 16) under their key names."""
    return {f"aug.{name}": getattr(aug, name) for name in ("Qt", "Rt", "Mt", "N", "Tt", "U")}
