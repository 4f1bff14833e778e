"""The fields of a :class:`~observer.model.DescriptorTSModel`, checked once.

:func:`checked_fields` is the one validator of the model's matrices (eq. 1), labels and
sample time: the dataclass's ``__init__`` and :meth:`DescriptorTSModel.from_matrices
<observer.model.DescriptorTSModel.from_matrices>` (which adds its conveniences: shared
2-D matrices, zero fault and feed-through matrices, default labels) both go through it,
once.  The structure of eq. (2) (``E = diag(I_r, 0)``, ``A22_i`` invertible) is checked by
the model itself.  Typed errors name the field, so no NaN or odd object reaches the maths.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np

from observer.exceptions import DimensionError, ModelError
from observer.validation import positive_number, real_array

__all__ = ["LABEL_DEFAULTS", "MATRIX_FIELDS", "checked_fields"]

#: The matrices of eq. (1), in the order of the dataclass.
MATRIX_FIELDS = ("E", "A", "B", "C", "D", "Fa", "Da", "Fs")


def _common_rule_count(A: np.ndarray, others) -> int:
    """``q`` of ``A``, checked against every other per-rule (3-D) matrix."""
    counts = {A.shape[0]} | {v.shape[0] for v in others if v is not None and v.ndim == 3}
    if len(counts) > 1:
        raise DimensionError(f"mismatched number of rules q across matrices: {sorted(counts)}")
    if A.shape[0] < 1:
        raise DimensionError("A: a model needs at least one rule, got a stack of 0 matrices")
    return A.shape[0]


def _matrix(name: str, value, required: bool = False) -> np.ndarray | None:
    """``value`` as a finite real float array (None stays None); ``ModelError`` otherwise."""
    if value is None:
        if required:
            raise ModelError(f"{name}: required, got None")
        return None
    return real_array(name, value, value_error=ModelError, type_error=ModelError)


def _stack(name: str, arr: np.ndarray, q: int | None) -> np.ndarray:
    """``arr`` (checked by :func:`_matrix`) with shape (q, a, b); a 2-D matrix is shared
    by all rules."""
    if arr.ndim == 2:
        if q is None:
            arr = arr[None]
        else:
            arr = np.broadcast_to(arr, (q, *arr.shape)).copy()
    elif arr.ndim != 3:
        raise DimensionError(f"{name}: expected a matrix or a stack of per-rule matrices, "
                             f"got an array with {arr.ndim} dimension(s)")
    return arr


def _labels(label: str, given, count: int, default: str) -> tuple[str, ...]:
    """Names of ``count`` states, inputs, outputs or faults (``default1, ...`` if None)."""
    if given is None:
        return tuple(f"{default}{i + 1}" for i in range(count))
    if isinstance(given, str | bytes) or not isinstance(given, Iterable):
        raise ModelError(f"{label}: expected a sequence of {count} names, got "
                         f"{type(given).__name__}")
    given = tuple(given)
    if not all(isinstance(s, str) for s in given):
        raise ModelError(f"{label}: every name must be a string, got {given!r:.80}")
    if len(given) != count:
        raise DimensionError(f"{label}: expected {count} names, got {len(given)}")
    return given


def _sample_time(value) -> float | None:
    """``None`` or a positive, finite number of seconds."""
    if value is None:
        return None
    return positive_number("sample_time", value, value_error=ModelError, type_error=ModelError)


def _shaped_stacks(given: dict, A: np.ndarray, q: int) -> dict[str, np.ndarray]:
    """Every per-rule stack of eq. (1), zeros for the omitted ones, shapes checked."""
    n = A.shape[1]
    B = _stack("B", given["B"], q)
    C = _stack("C", given["C"], q)
    m, p = B.shape[2], C.shape[1]
    if p < 1:
        raise DimensionError("C: a model needs at least one output, got 0 rows")
    Fa = np.zeros((q, n, 0)) if given["Fa"] is None else _stack("Fa", given["Fa"], q)
    Fs = np.zeros((q, p, 0)) if given["Fs"] is None else _stack("Fs", given["Fs"], q)
    D = np.zeros((q, p, m)) if given["D"] is None else _stack("D", given["D"], q)
    Da = np.zeros((q, p, Fa.shape[2])) if given["Da"] is None else _stack("Da", given["Da"], q)
    stacks = {"A": A, "B": B, "C": C, "D": D, "Fa": Fa, "Da": Da, "Fs": Fs}
    expected = {
        "B": (q, n, m),
        "C": (q, p, n),
        "D": (q, p, m),
        "Fa": (q, n, Fa.shape[2]),
        "Da": (q, p, Fa.shape[2]),
        "Fs": (q, p, Fs.shape[2]),
    }
    for name, shape in expected.items():
        if stacks[name].shape != shape:
            raise DimensionError(
                f"{name}: expected shape {shape} (q, rows, cols), got {stacks[name].shape}"
            )
    return stacks


LABEL_DEFAULTS = {"state_names": "z", "input_names": "u", "output_names": "y",
                   "fault_names": "f"}


def checked_fields(matrices: dict, labels: dict, sample_time, *, shared: bool) -> dict:
    """Every field of :class:`DescriptorTSModel`, checked once (the one validator).

    ``shared`` (:meth:`DescriptorTSModel.from_matrices`): ``Fa, Fs, D, Da`` may be None
    (zeros), a 2-D matrix is shared by every rule, a label None gets its default names.
    Otherwise (the dataclass's own ``__init__``) every matrix is given with its final
    number of dimensions and an empty label tuple stays empty.
    """
    given = {k: _matrix(k, v, required=not shared or k in ("E", "A", "B", "C"))
             for k, v in matrices.items()}
    if not shared:
        for name, arr in given.items():
            if arr.ndim != (2 if name == "E" else 3):
                raise DimensionError(f"{name}: expected {2 if name == 'E' else 3} "
                                     f"dimensions, got shape {arr.shape}")
    A = _stack("A", given["A"], None)
    q = _common_rule_count(A, [v for k, v in given.items() if k != "E"])
    if A.shape[1] != A.shape[2]:
        raise DimensionError(f"A: each A_i must be square, got {A.shape[1:]}")
    n = A.shape[1]
    if given["E"].shape != (n, n):
        raise DimensionError(f"E: expected shape {(n, n)}, got {given['E'].shape}")
    stacks = _shaped_stacks(given, A, q)
    counts = {"state_names": n, "input_names": stacks["B"].shape[2],
              "output_names": stacks["C"].shape[1],
              "fault_names": stacks["Fa"].shape[2] + stacks["Fs"].shape[2]}
    names = {label: labels[label] if not shared and labels[label] == () else
             _labels(label, labels[label], count, LABEL_DEFAULTS[label] if shared else "")
             for label, count in counts.items()}
    return {"E": given["E"], **stacks, **names, "sample_time": _sample_time(sample_time)}
