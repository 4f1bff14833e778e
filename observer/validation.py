"""Argument checks shared by the public functions of the package.

Each check either returns the argument in the form the mathematics needs (a float, a
float64 array) or raises one of :mod:`observer.exceptions` with a message that starts
with the argument's name (``"beta: ..."``), so that no ``TypeError``, ``OverflowError``
or NaN of numpy's own comes out of a public function for a bad argument.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping

import numpy as np

from observer.exceptions import ArgumentTypeError, ParameterError

__all__ = ["positive_number", "real_array", "real_number", "unit_interval"]

#: numpy dtype kinds that are real numbers (bool, signed, unsigned, floating).
_REAL_KINDS = "biuf"


def _describe(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def real_array(name: str, value, *, allow_nan: bool = False,
               value_error: type[Exception] = ParameterError,
               type_error: type[Exception] = ArgumentTypeError) -> np.ndarray:
    """``value`` as a float64 array of finite real numbers.

    Parameters
    ----------
    name : str
        The argument's name, first word of every message.
    allow_nan : bool
        Accept NaN entries (a measurement that was not sampled); inf is refused anyway.
    value_error, type_error : exception classes
        Raised for non-finite entries and for values that are no real numbers at all
        (strings, mappings, ragged nests, complex numbers, objects).

    Notes
    -----
    A float64 array is returned as it is (no copy), so a check never changes a result.
    A complex array is refused rather than cast (numpy would drop the imaginary part with
    a ``ComplexWarning``).
    """
    if isinstance(value, str | bytes | Mapping | set | frozenset) or value is None:
        raise type_error(f"{name}: expected an array of real numbers, got "
                         f"{type(value).__name__} {_describe(value)}")
    try:
        arr = np.asarray(value)
    except OverflowError:  # an integer beyond any float among floats
        raise value_error(f"{name}: an entry is too large for a float") from None
    except (ValueError, TypeError) as exc:  # ragged nests, odd sequences
        raise type_error(f"{name}: not a rectangular array of real numbers ({exc})") from None
    if arr.dtype.kind == "c":
        raise type_error(f"{name}: complex entries are not accepted (the model is real); "
                         "pass the real part explicitly if that is meant")
    if arr.dtype.kind == "O":
        arr = _object_to_float(name, arr, type_error, value_error)
    elif arr.dtype.kind not in _REAL_KINDS:
        raise type_error(f"{name}: expected real numbers, got an array of dtype {arr.dtype}")
    with np.errstate(over="ignore"):  # huge integers become inf, refused just below
        arr = np.asarray(arr, dtype=np.float64)
    bad = np.isinf(arr) if allow_nan else ~np.isfinite(arr)
    if bad.any():
        what = "infinite" if allow_nan else "NaN or infinite"
        raise value_error(f"{name}: contains {what} entries (first at index "
                          f"{tuple(int(i) for i in np.argwhere(bad)[0])})")
    return arr


def _object_to_float(name: str, arr: np.ndarray, type_error: type[Exception],
                     value_error: type[Exception]) -> np.ndarray:
    """An object array of numbers (Fractions, huge ints, Decimals) as float64."""
    if any(isinstance(v, complex | np.complexfloating) for v in arr.flat):
        raise type_error(f"{name}: complex entries are not accepted (the model is real)")
    if any(isinstance(v, str | bytes | bool | np.bool_) or v is None for v in arr.flat):
        raise type_error(f"{name}: expected real numbers, got strings, booleans or None "
                         "among the entries")
    try:
        with np.errstate(over="ignore"):
            return arr.astype(np.float64)
    except OverflowError:
        raise value_error(f"{name}: an entry is too large for a float") from None
    except (TypeError, ValueError):
        kinds = sorted({type(v).__name__ for v in arr.flat})
        raise type_error(f"{name}: expected real numbers, got entries of type(s) "
                         f"{', '.join(kinds[:4])}") from None


def real_number(name: str, value, *, value_error: type[Exception] = ParameterError,
                type_error: type[Exception] = ArgumentTypeError) -> float:
    """``value`` as a finite Python float; bools and non-numbers are refused."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        if isinstance(value, np.ndarray) and value.shape == () and value.dtype.kind in "iuf":
            value = value.item()
        else:
            raise type_error(f"{name}: expected a real number, got "
                             f"{type(value).__name__} {_describe(value)}")
    try:
        number = float(value)
    except (OverflowError, ValueError, TypeError):
        raise value_error(f"{name}: not representable as a float: {_describe(value)}") from None
    if not math.isfinite(number):
        raise value_error(f"{name}: must be finite, got {number!r}")
    return number


def positive_number(name: str, value, **kwargs) -> float:
    """A finite real number ``> 0``."""
    number = real_number(name, value, **kwargs)
    if not number > 0.0:
        raise kwargs.get("value_error", ParameterError)(
            f"{name}: must be positive, got {number!r}")
    return number


def unit_interval(name: str, value, **kwargs) -> float:
    """A real number in the open interval (0, 1)."""
    number = real_number(name, value, **kwargs)
    if not 0.0 < number < 1.0:
        raise kwargs.get("value_error", ParameterError)(
            f"{name}: must lie in (0, 1), got {number!r}")
    return number
