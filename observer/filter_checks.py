"""What the filters of :mod:`observer.filters` share: the trajectory they return
(:class:`FilterTrajectory`) and their argument checks (shapes, covariances, records).

Each check returns the argument in the form the filters compute with (a float64 array of
the right shape) or raises one of :mod:`observer.exceptions` naming the argument.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from observer.exceptions import (
    ArgumentTypeError,
    DimensionError,
    DivergenceError,
    ParameterError,
    SignalError,
)
from observer.validation import real_array

__all__ = ["FilterTrajectory", "LinearizedFunction"]  # the checks: private to the filters

#: ``fn(x, u) -> (value, jacobian)``: a model function and its Jacobian with respect to
#: ``x``, both evaluated at ``(x, u)``.
LinearizedFunction = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass
class FilterTrajectory:
    """A filter's signals over a record, one row per sample ``k``.

    Attributes
    ----------
    x_pred : (N, n) ``x_{k|k-1}``, the prediction of sample ``k`` from ``y_0 .. y_{k-1}``.
    y_pred : (N, p) ``h(x_{k|k-1}, u_k)``, the predicted output of sample ``k``.
    x_next : (n,) ``x_{N|N-1}``, the prediction after the last sample.
    p_pred_diag : (N, n) diagonal of the prior covariance ``P_{k|k-1}``.
    """

    x_pred: np.ndarray
    y_pred: np.ndarray
    x_next: np.ndarray
    p_pred_diag: np.ndarray


#: Relative tolerance of the symmetry and semidefiniteness checks of a covariance.
_COV_TOL = 1e-9


def _check_square(name: str, mat: np.ndarray, size: int) -> None:
    if mat.shape != (size, size):
        raise DimensionError(f"{name}: expected shape ({size}, {size}), got {mat.shape}")


def _matrix(name: str, value, ndim: int = 2) -> np.ndarray:
    """A finite real array with ``ndim`` dimensions (ParameterError / ArgumentTypeError)."""
    arr = real_array(name, value)
    if arr.ndim != ndim:
        raise DimensionError(f"{name}: expected {ndim} dimension(s), got shape {arr.shape}")
    return arr


def _covariance(name: str, value, definite: bool) -> np.ndarray:
    """A symmetric positive semidefinite (``definite``: definite) square matrix."""
    M = _matrix(name, value)
    if M.shape[0] != M.shape[1]:
        raise DimensionError(f"{name}: expected a square matrix, got shape {M.shape}")
    scale = max(float(np.abs(M).max(initial=0.0)), 1e-300)
    if np.abs(M - M.T).max(initial=0.0) > _COV_TOL * scale:
        raise ParameterError(f"{name}: a covariance must be symmetric")
    low = float(np.linalg.eigvalsh(M).min(initial=np.inf))
    if (low <= 0.0) if definite else (low < -_COV_TOL * scale):
        kind = "positive definite" if definite else "positive semidefinite"
        raise ParameterError(f"{name}: must be {kind}, smallest eigenvalue {low:.3g}")
    return M


def _as_2d(u, y, m: int, p: int) -> tuple[np.ndarray, np.ndarray]:
    """``u`` (N, m) finite and ``y`` (N, p) without inf (NaN: not sampled)."""
    u = real_array("u", u, value_error=SignalError, type_error=SignalError)
    y = real_array("y", y, allow_nan=True, value_error=SignalError, type_error=SignalError)
    if u.ndim == 1:
        u = u[:, None]
    if y.ndim == 1:
        y = y[:, None]
    n_samples = y.shape[0] if y.ndim else 0
    if u.shape != (n_samples, m) or y.shape != (n_samples, p):
        raise DimensionError(
            f"u, y: expected shapes ({n_samples}, {m}) and ({n_samples}, {p}), "
            f"got {u.shape} and {y.shape}"
        )
    return u, y


def _vector(name: str, value, size: int, allow_nan: bool = False) -> np.ndarray:
    vec = np.atleast_1d(real_array(name, value, allow_nan=allow_nan, value_error=SignalError,
                                   type_error=SignalError))
    if vec.shape != (size,):
        raise DimensionError(f"{name}: expected shape ({size},), got {vec.shape}")
    return vec


def _linearised(name: str, result, rows: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    """What a :data:`LinearizedFunction` returned: a (rows,) value and (rows, n) Jacobian."""
    try:
        value, jac = result
    except (TypeError, ValueError):
        raise ArgumentTypeError(f"{name}: must return (value, jacobian), got "
                                f"{type(result).__name__}") from None
    value = np.asarray(value, dtype=float) if not isinstance(value, np.ndarray) else value
    jac = np.asarray(jac, dtype=float) if not isinstance(jac, np.ndarray) else jac
    if value.shape != (rows,) or jac.shape != (rows, n):
        raise DimensionError(f"{name}: returned shapes {value.shape} and {jac.shape}, "
                             f"expected ({rows},) and ({rows}, {n})")
    return value, jac


def _raise_if_diverged(name: str, *arrays: np.ndarray) -> None:
    for arr in arrays:
        if not np.isfinite(arr).all():
            rows = np.isfinite(arr.reshape(arr.shape[0], -1)).all(axis=1) if arr.ndim else [0]
            k = int(np.argmin(rows))
            raise DivergenceError(f"{name}: the estimate overflows to inf or NaN at sample "
                                  f"{k} (a filter far outside its model's range)")
