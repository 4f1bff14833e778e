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

import os
import tomllib
import zipfile
from pathlib import Path

import numpy as np

from observer.exceptions import ArgumentTypeError, ModelError, ModelFileError
from observer.model import DescriptorTSModel
from observer.validation import positive_number, real_array

__all__ = ["load_mean_value_vertices", "load_model", "load_model_and_vertices", "save_model_npz"]

_MATRICES = ("E", "A", "B", "C", "Fa", "Fs", "D", "Da")
_LABELS = ("state_names", "input_names", "output_names", "fault_names")
_VERTICES = "mean_value_vertices"


def _file_matrix(source: str, key: str, value) -> np.ndarray:
    """A matrix of a model file: real, finite numbers, else one line naming file and key."""
    if _has_bool(value):
        raise ModelFileError(f"{source}: {key}: expected numbers, got true/false entries")
    if isinstance(value, np.ndarray) and value.dtype.kind == "b":
        raise ModelFileError(f"{source}: {key}: expected numbers, got a boolean array")
    return real_array(f"{source}: {key}", value, value_error=ModelFileError,
                      type_error=ModelFileError)


def _has_bool(value) -> bool:
    """Whether a nest of lists (TOML) holds a boolean anywhere."""
    if isinstance(value, bool):
        return True
    return isinstance(value, list) and any(_has_bool(v) for v in value)


def _file_labels(source: str, key: str, value) -> list[str]:
    """Labels of a model file: a list (TOML) or an array (npz) of strings."""
    if isinstance(value, np.ndarray) and value.dtype.kind == "U" and value.ndim <= 1:
        return [str(s) for s in np.atleast_1d(value).tolist()]
    if isinstance(value, list) and all(isinstance(s, str) for s in value):
        return list(value)
    raise ModelFileError(f"{source}: {key}: expected an array of strings, got "
                         f"{type(value).__name__} {value!r:.60}")


def _file_sample_time(source: str, value) -> float:
    """``sample_time`` of a model file: a positive, finite number of seconds."""
    if isinstance(value, np.ndarray) and value.dtype.kind not in "iuf":
        value = value.item() if value.shape == () else value
    return positive_number(f"{source}: sample_time", value, value_error=ModelFileError,
                           type_error=ModelFileError)


def _from_mapping(data: dict, source: str) -> DescriptorTSModel:
    unknown = set(data) - set(_MATRICES) - set(_LABELS) - {"sample_time", _VERTICES}
    if unknown:
        raise ModelFileError(f"{source}: unknown key(s) {sorted(unknown)}")
    for key in ("E", "A", "B", "C"):
        if key not in data:
            raise ModelFileError(f"{source}: missing required matrix {key!r}")
    kwargs = {key: _file_matrix(source, key, data[key]) for key in _MATRICES if key in data}
    for key in _LABELS:
        if key in data:
            kwargs[key] = _file_labels(source, key, data[key])
    if "sample_time" in data:
        kwargs["sample_time"] = _file_sample_time(source, data["sample_time"])
    try:
        return DescriptorTSModel.from_matrices(**kwargs)
    except ModelError as exc:
        raise type(exc)(f"{source}: {exc}") from None


def _model_path(path) -> Path:
    """``path`` as an existing file; typed errors otherwise."""
    if not isinstance(path, str | os.PathLike):
        raise ArgumentTypeError(f"path: expected a file path, got {type(path).__name__}")
    path = Path(path)
    try:
        is_file = path.is_file()
    except (OSError, ValueError):  # a name the OS refuses (embedded NUL, too long)
        is_file = False
    if not is_file:
        raise ModelFileError(f"{path}: no such model file")
    return path


def _read_npz(path: Path) -> dict:
    """The named arrays of an ``.npz`` file (no pickles)."""
    try:
        loaded = np.load(path, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):  # a .npy renamed .npz
            raise ModelFileError(f"{path}: not a readable .npz file (no named arrays)")
        with loaded as npz:
            return {k: npz[k] for k in npz.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile) as exc:
        raise ModelFileError(f"{path}: not a readable .npz file ({exc})") from None


def _read_mapping(path: str | Path) -> tuple[dict, Path]:
    """The key -> value mapping of a ``.toml`` or ``.npz`` model file."""
    path = _model_path(path)
    suffix = path.suffix.lower()
    if suffix == ".toml":
        try:
            return tomllib.loads(path.read_text()), path
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ModelFileError(f"{path}: not valid TOML ({exc})") from None
        except OSError as exc:
            raise ModelFileError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if suffix == ".npz":
        return _read_npz(path), path
    raise ModelFileError(f"{path}: unsupported model file type {suffix!r} (use .toml or .npz)")


def load_model(path: str | Path) -> DescriptorTSModel:
    """Read and validate a model from ``.toml`` or ``.npz``.

    Raises
    ------
    ModelFileError
        The file is missing or unreadable; has unknown or missing keys; a matrix is not
        real and finite (complex, strings, NaN, inf); a label is not a string;
        ``sample_time`` is not a positive, finite number.  One line, naming the file and
        the key.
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
    if isinstance(n1, bool) or not isinstance(n1, int | np.integer) or n1 < 1:
        raise ArgumentTypeError(f"n1: expected a positive integer, got {n1!r:.40}")
    data, path = _read_mapping(path)
    return _vertices(data, str(path), n1)


def load_model_and_vertices(path: str | Path) -> tuple[DescriptorTSModel, np.ndarray | None]:
    """The model of :func:`load_model` and its stated ``mean_value_vertices`` (or None),
    from one read of the file; the vertices are checked against the model's
    ``n1 = r + n_f`` (eq. 16).

    Raises
    ------
    ModelFileError, DimensionError, AssumptionError
        As :func:`load_model` and :func:`load_mean_value_vertices`.
    """
    data, path = _read_mapping(path)
    model = _from_mapping(data, str(path))
    return model, _vertices(data, str(path), model.r + model.n_f)


def _vertices(data: dict, source: str, n1: int) -> np.ndarray | None:
    """The key ``mean_value_vertices`` of a read model file as (nv, n1, n1), or None."""
    if _VERTICES not in data:
        return None
    V = _file_matrix(source, _VERTICES, data[_VERTICES])
    if V.ndim != 3 or V.shape[0] < 1 or V.shape[1:] != (n1, n1):
        raise ModelFileError(f"{source}: {_VERTICES}: needs finite matrices of shape "
                             f"({n1}, {n1}) (Qt of eq. 16), got shape {V.shape}")
    return V


def save_model_npz(model: DescriptorTSModel, path: str | Path) -> None:
    """Write ``model`` as an ``.npz`` readable by :func:`load_model`.

    Raises
    ------
    ArgumentTypeError
        ``model`` is no :class:`DescriptorTSModel`, or ``path`` no file path.
    ModelFileError
        The file cannot be written.
    """
    if not isinstance(model, DescriptorTSModel):
        raise ArgumentTypeError(f"model: expected a DescriptorTSModel, got "
                                f"{type(model).__name__}")
    if not isinstance(path, str | os.PathLike):
        raise ArgumentTypeError(f"path: expected a file path, got {type(path).__name__}")
    arrays = {k: getattr(model, k) for k in _MATRICES}
    for key in _LABELS:
        arrays[key] = np.array(getattr(model, key), dtype=str)
    if model.sample_time is not None:
        arrays["sample_time"] = np.array(model.sample_time)
    try:
        np.savez(path, **arrays)
    except (OSError, ValueError) as exc:
        raise ModelFileError(f"{path}: cannot write the model ({exc})") from None
