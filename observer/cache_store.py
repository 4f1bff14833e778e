"""Where the on-disk caches live and how an entry is stored (plain Python and numpy).

The storage half of :mod:`observer.cache` (the synthesis results and certificates) and
of :mod:`observer.numeric_cache` (deterministic numerical results: ``expm``, the DARE),
importing neither the LMI code nor scipy.  An entry is one ``.npz`` file named by its
key: the result's arrays plus its scalars as a JSON document (``__meta__``); nothing is
pickled, and it is read with ``allow_pickle=False``.

* Writes are atomic: a temporary file in the entry's directory, then :func:`os.replace`.
  Two processes writing the same key leave one whole entry (the last one wins; both are
  the same answer).
* An entry that cannot be read, is not of this format or is not the key's is a miss, and
  the next write replaces it.
* Location: ``$TESTBED_CACHE_DIR``, else the user cache directory
  (``$XDG_CACHE_HOME/ts-observer-testbed``, by default ``~/.cache/ts-observer-testbed``;
  ``~/Library/Caches`` on macOS, ``%LOCALAPPDATA%`` on Windows).
* Disabled by ``TESTBED_NO_CACHE=1`` (any value but ``""`` and ``"0"``) or
  ``SynthesisCache(enabled=False)`` (the CLI's ``--no-cache``).
"""

from __future__ import annotations

import functools
import importlib.metadata
import json
import os
import sys
import tempfile
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "APP_NAME",
    "FORMAT",
    "SynthesisCache",
    "cache_directory",
    "default_cache",
    "distribution_version",
]

#: The entry format (the layout of the ``.npz`` file).
FORMAT = "ts-observer-cache/1"
APP_NAME = "ts-observer-testbed"


def cache_directory() -> Path:
    """``$TESTBED_CACHE_DIR``, else the platform's user cache directory for this package."""
    given = os.environ.get("TESTBED_CACHE_DIR")
    if given:
        return Path(given).expanduser()
    home = Path.home()
    if sys.platform == "win32":
        base = Path(os.environ.get("LOCALAPPDATA") or home / "AppData" / "Local")
        return base / APP_NAME / "Cache"
    if sys.platform == "darwin":
        return home / "Library" / "Caches" / APP_NAME
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg and Path(xdg).is_absolute() else home / ".cache") / APP_NAME


def _disabled_by_environment() -> bool:
    return os.environ.get("TESTBED_NO_CACHE", "") not in ("", "0")


@dataclass
class SynthesisCache:
    """One cache directory; ``hits`` and ``misses`` count the look-ups of this object.

    Parameters
    ----------
    directory : path, optional
        Where the entries live (:func:`cache_directory` by default).
    enabled : bool, optional
        False: every look-up misses and nothing is written.  By default enabled unless
        ``TESTBED_NO_CACHE`` is set.
    """

    directory: Path | None = None
    enabled: bool | None = None
    hits: int = field(default=0, init=False)
    misses: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        self.directory = cache_directory() if self.directory is None else Path(self.directory)
        if self.enabled is None:
            self.enabled = not _disabled_by_environment()

    def path(self, kind: str, key: str) -> Path:
        """The file of entry ``key`` of ``kind`` (``"synthesis"``, ``"certificate"``)."""
        return self.directory / kind / f"{key}.npz"

    def get(self, kind: str, key: str,
            decode: Callable[[dict, dict], Any] | None = None) -> Any:
        """The entry's arrays and JSON document (``decode``: the result
        ``decode(arrays, document)`` makes of them), or None: a miss (absent, unreadable,
        or ``decode`` raised ``KeyError``, ``TypeError`` or ``ValueError``)."""
        entry = _read(self.path(kind, key), key) if self.enabled else None
        if entry is not None and decode is not None:
            try:
                entry = decode(*entry)
            except (KeyError, TypeError, ValueError):
                entry = None
        if entry is None:
            self.misses += 1
        else:
            self.hits += 1
        return entry

    def put(self, kind: str, key: str, arrays: Mapping[str, np.ndarray], meta: dict) -> bool:
        """Write the entry atomically; False (and nothing written) when disabled or the
        directory is not writable."""
        if not self.enabled:
            return False
        target = self.path(kind, key)
        document = json.dumps({"format": FORMAT, "key": key, **meta}, sort_keys=True)
        try:
            target.parent.mkdir(parents=True, exist_ok=True)
            _write_atomically(target, {**arrays, "__meta__": np.frombuffer(
                document.encode(), dtype=np.uint8)})
        except OSError:
            return False
        return True


def _write_atomically(target: Path, arrays: Mapping[str, np.ndarray]) -> None:
    """``np.savez`` to a temporary file beside ``target``, then :func:`os.replace`."""
    handle, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "wb") as f:
            np.savez(f, **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _read(path: Path, key: str) -> tuple[dict[str, np.ndarray], dict] | None:
    """The entry at ``path`` if it is a whole entry of this format for ``key``."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(z["__meta__"].tobytes().decode())
            arrays = {name: z[name] for name in z.files if name != "__meta__"}
    except Exception:  # absent, truncated, not a zip, not JSON...: a miss, rewritten later
        return None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT or meta.get("key") != key:
        return None
    return arrays, meta


def default_cache() -> SynthesisCache:
    """A :class:`SynthesisCache` at :func:`cache_directory`, enabled unless
    ``TESTBED_NO_CACHE`` says otherwise."""
    return SynthesisCache()


def _resolve(cache: SynthesisCache | bool | None) -> SynthesisCache:
    if isinstance(cache, SynthesisCache):
        return cache
    return SynthesisCache(enabled=False) if cache is False else default_cache()


@functools.cache
def distribution_version(distribution: str | None) -> str | None:
    """The installed version of ``distribution`` from its package metadata (nothing is
    imported); None when it is not installed (or ``distribution`` is None).  Read once
    per process (a metadata look-up costs milliseconds; a run asks a dozen times)."""
    if distribution is None:
        return None
    try:
        return importlib.metadata.version(distribution)
    except importlib.metadata.PackageNotFoundError:
        return None
