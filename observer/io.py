"""Load a user's descriptor T-S model from a file (TOML or ``.npz`` with named arrays).

TOML layout (matrices as nested arrays; per-rule matrices as ``[rule][row][col]`` or a
2-D matrix shared by every rule)::

    sample_time = 0.012                     # optional
    state_names = ["x1", "x2", "a"]         # optional labels
    E  = [[1, 0, 0], [0, 1, 0], [0, 0, 0]]
    A  = [ [[...], [...], [...]],  [[...], [...], [...]] ]   # q = 2 rules
    B  = [[0], [1], [0]]
    C  = [[1, 0, 0]]
    Fa = [[0], [1], [0]]                    # optional
    Fs = [[1]]                              # optional
    # D, Da optional (zero)
    # optional, for method "meanvalue" (docs/method.md section 9): the reduced augmented
    # matrices Qt(s_v) of eq. (16), shape (n1, n1) with n1 = r + n_faults, at the vertices
    # of the range of the premise-dependent part (its Jacobian) on your region
    mean_value_vertices = [ [[...], ...], [[...], ...] ]

An ``.npz`` file holds the same keys as arrays (labels as arrays of strings).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import tomllib

from observer.exceptions import ModelError, ModelFileError
from observer.model import DescriptorTSModel

__all__ = ["load_mean_value_vertices", "load_model", "save_model_npz"]

_MATRICES = ("E", "A", "B", "C", "Fa", "Fs", "D", "Da")
_LABELS = ("state_names", "input_names", "output_names", "fault_names")
_VERTICES = "mean_value_vertices"


def _from_mapping(data: dict, source: str) -> DescriptorTSModel:
    unknown = set(data) - set(_MATRICES) - set(_LABELS) - {"sample_time", _VERTICES}
    if unknown:
        raise ModelFileError(f"{source}: unknown key(s) {sorted(unknown)}")
    for key in ("E", "A", "B", "C"):
        if key not in data:
            raise ModelFileError(f"{source}: missing required matrix {key!r}")
    kwargs = {}
    for key in _MATRICES:
        if key in data:
            try:
                kwargs[key] = np.asarray(data[key], dtype=float)
            except (TypeError, ValueError) as exc:
                raise ModelFileError(f"{source}: {key}: not a numeric matrix ({exc})") from None
    for key in _LABELS:
        if key in data:
            kwargs[key] = [str(s) for s in np.atleast_1d(data[key]).tolist()]
    if "sample_time" in data:
        kwargs["sample_time"] = float(np.asarray(data["sample_time"]))
    try:
        return DescriptorTSModel.from_matrices(**kwargs)
    except ModelError as exc:
        raise type(exc)(f"{source}: {exc}") from None


def _read_mapping(path: str | Path) -> tuple[dict, Path]:
    """The key -> value mapping of a ``.toml`` or ``.npz`` model file."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"{path}: no such model file")
    suffix = path.suffix.lower()
    if suffix == ".toml":
        try:
            return tomllib.loads(path.read_text()), path
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ModelFileError(f"{path}: not valid TOML ({exc})") from None
    if suffix == ".npz":
        try:
            with np.load(path, allow_pickle=False) as npz:
                return {k: npz[k] for k in npz.files}, path
        except (OSError, ValueError) as exc:
            raise ModelFileError(f"{path}: not a readable .npz file ({exc})") from None
    raise ModelFileError(f"{path}: unsupported model file type {suffix!r} (use .toml or .npz)")


def load_model(path: str | Path) -> DescriptorTSModel:
    """Read and validate a model from ``.toml`` or ``.npz``.

    Raises
    ------
    ModelFileError
        The file is missing, unreadable, or has unknown or missing keys.
    DimensionError, AssumptionError
        The matrices do not form a valid model (the message starts with the file name).
    """
    data, path = _read_mapping(path)
    return _from_mapping(data, str(path))


def load_mean_value_vertices(path: str | Path, n1: int) -> np.ndarray | None:
    """The user-stated vertices ``Qt(s_v)`` of ``method = "meanvalue"``, or None.

    Parameters
    ----------
    path : str or Path
        The model file (see the module docstring, key ``mean_value_vertices``).
    n1 : int
        ``r + n_faults`` of the model's augmented state (eq. 16).

    Raises
    ------
    ModelFileError
        The key is present but not a non-empty stack of finite (n1, n1) matrices.
    """
    data, path = _read_mapping(path)
    if _VERTICES not in data:
        return None
    try:
        V = np.asarray(data[_VERTICES], dtype=float)
    except (TypeError, ValueError) as exc:
        raise ModelFileError(f"{path}: {_VERTICES}: not numeric matrices ({exc})") from None
    if V.ndim != 3 or V.shape[0] < 1 or V.shape[1:] != (n1, n1) or not np.isfinite(V).all():
        raise ModelFileError(f"{path}: {_VERTICES}: needs finite matrices of shape "
                             f"({n1}, {n1}) (Qt of eq. 16), got shape {V.shape}")
    return V


def save_model_npz(model: DescriptorTSModel, path: str | Path) -> None:
    """Write ``model`` as an ``.npz`` readable by :func:`load_model`."""
    arrays = {k: getattr(model, k) for k in _MATRICES}
    for key in _LABELS:
        arrays[key] = np.array(getattr(model, key), dtype=str)
    if model.sample_time is not None:
        arrays["sample_time"] = np.array(model.sample_time)
    np.savez(path, **arrays)
