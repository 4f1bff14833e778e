"""The robot estimators' record loops in compiled code, and when they are used.

A run of the default scenario filters 6 666 samples with three estimators. In numpy a
sample costs 11 us (T-S), 22 us (EKF) and 5 us (Kalman): per-call overhead, not
arithmetic, for matrices of size 6. That is half the cost of the physics again.
``testbed/estimators/_loops.pyx`` holds the same three loops in C (Cython, built by
``pip install``). This module hands them to the estimators through the observer classes'
``use_record_loop`` hooks:

* :meth:`observer.FuzzyObserver.use_record_loop` with the two sector rules and the weights
  from the estimate (:func:`testbed.robot.premise.premise_from_estimate`);
* :meth:`observer.filters.ExtendedKalmanFilter.use_record_loop` with the robot's RK4
  transition (:class:`~testbed.estimators.ekf_transition.RobotTransition`) and a linear
  output;
* :meth:`observer.filters.SteadyStateKalmanFilter.use_record_loop`.

The numpy loops in :mod:`observer` stay the reference. The compiled loops compute the same
equations with the terms in the same order. Their matrix products are summed left to
right, so they agree with numpy's BLAS to rounding, not bit for bit: tests/test_compiled_loops.py
bounds the difference over whole records. ``TESTBED_LOOPS=numpy`` in the environment runs
the numpy loops everywhere. So does an install where nothing compiled (the extension is
optional in pyproject.toml). Each estimator's summary says which loop it ran
(``estimators.<name>.loop``).
"""

from __future__ import annotations

import contextvars
import functools
import math
import os
from collections.abc import Iterator
from contextlib import contextmanager

import numpy as np

from observer import FuzzyObserver
from observer.exceptions import DivergenceError
from observer.filters import ExtendedKalmanFilter, SteadyStateKalmanFilter
from testbed.estimators.ekf_transition import MONOMIALS, RobotTransition
from testbed.robot.premise import premise_from_estimate, sector_rho

try:
    import testbed.estimators._loops as _loops
except ImportError:  # not built (no compiler at install): the numpy loops
    _loops = None

__all__ = [
    "COMPILED",
    "ENV_VAR",
    "compiled_enabled",
    "numpy_loops",
    "use_ekf_loop",
    "use_kalman_loop",
    "use_ts_loop",
]

#: The environment variable that selects the loops: ``numpy`` for the reference loops.
ENV_VAR = "TESTBED_LOOPS"

#: The compiled loops were built and import.
COMPILED = _loops is not None


_NUMPY_HERE = contextvars.ContextVar("testbed_numpy_loops", default=False)


def compiled_enabled() -> bool:
    """The compiled loops are built and not switched off (``TESTBED_LOOPS=numpy``, or
    inside :func:`numpy_loops`)."""
    return (COMPILED and not _NUMPY_HERE.get()
            and os.environ.get(ENV_VAR, "").strip().lower() != "numpy")


@contextmanager
def numpy_loops() -> Iterator[None]:
    """The estimators built inside use the numpy loops.

    A closed loop (``[control]``) fed back the estimates of ``step``, which the numpy loop
    of ``run`` reproduces bit for bit; its record is re-run so, and it then holds the very
    numbers that were fed back.
    """
    token = _NUMPY_HERE.set(True)
    try:
        yield
    finally:
        _NUMPY_HERE.reset(token)


def _fits(*sizes: int) -> bool:
    """Every size is one the loops' scratch arrays take (call after :func:`compiled_enabled`)."""
    return all(0 < s <= _loops.MAX_SIZE for s in sizes)


def _c(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


#: The monomials ``ekf_robot_loop`` evaluates, in its order after the constant: g1, g2, g3,
#: g4, g1 g3, g1 g4, g2 g4 (bit ``i``: the cosine of stage ``i + 1``).
_LOOP_MONOMIALS = (0b0001, 0b0010, 0b0100, 0b1000, 0b0101, 0b1001, 0b1010)


def _premise_sector(premise) -> float | None:
    """The sector ``R`` of ``premise`` when it is
    :func:`~testbed.robot.premise.sector_premise`'s (``premise_from_estimate`` itself, or
    bound to ``sector_rad`` alone), else None."""
    if premise is premise_from_estimate:
        return math.pi
    if (isinstance(premise, functools.partial) and premise.func is premise_from_estimate
            and not premise.args and set(premise.keywords) == {"sector_rad"}):
        return float(premise.keywords["sector_rad"])
    return None


def use_ts_loop(observer: FuzzyObserver) -> str:
    """Give ``observer`` the compiled loop of eq. (17) when its premise is the sector
    premise (:func:`testbed.robot.premise.sector_premise`, the link angle ``x1[1]``).

    The loop computes those weights itself, so any other premise keeps numpy; a premise
    set after the hand-over makes the loop hand the record back to numpy.

    Returns
    -------
    str
        ``"compiled"``, or ``"numpy"`` (not built, switched off, another premise, or sizes
        it does not take).
    """
    aug, premise = observer.aug, observer.premise
    sector_rad = _premise_sector(premise)
    if not (compiled_enabled() and sector_rad is not None and aug.q == 2 and aug.n1 > 1
            and _fits(aug.n1, aug.m, aug.p, observer._alg.shape[1])):
        observer.use_record_loop(None)
        return "numpy"
    lo = 0.0 if sector_rad == math.pi else float(sector_rho(sector_rad)[0])
    dyn, out, alg = (_c(s) for s in (observer._dyn, observer._out, observer._alg))

    def loop(u, y, x):
        if observer.premise is not premise:  # changed after the hand-over: numpy's loop
            observer.use_record_loop(None)
            traj = observer._run(u, y, x, None)
            return traj.x1, traj.x2, traj.y, traj.weights, traj.x1_next
        N = y.shape[0]
        X1, X2 = np.empty((N, aug.n1)), np.empty((N, alg.shape[1]))
        Y, MU, x_next = np.empty((N, aug.p)), np.empty((N, 2)), np.empty(aug.n1)
        _loops.ts_sector_loop(dyn, out, alg, _c(u), _c(y), _c(x), 1, lo, X1, X2, Y, MU,
                              x_next)
        return X1, X2, Y, MU, x_next

    observer.use_record_loop(loop)
    return "compiled"


def use_ekf_loop(ekf: ExtendedKalmanFilter, transition: RobotTransition) -> str:
    """Give ``ekf`` (linear output, ``transition`` its prediction: a
    :class:`~testbed.estimators.ekf_transition.RobotTransition` itself, not a subclass, of
    the filter's state size) the compiled loop; a transition set after the hand-over makes
    the loop hand the record back to numpy.

    Returns
    -------
    str
        ``"compiled"`` or ``"numpy"`` (see :func:`use_ts_loop`; also a nonlinear output).
    """
    fused = ekf._fused
    if not (compiled_enabled() and fused is not None and type(transition) is RobotTransition
            and MONOMIALS == _LOOP_MONOMIALS
            and transition._coefficients.shape == (1 + len(MONOMIALS), ekf.n * ekf.n)
            and ekf.transition is transition and fused.transition is transition
            and transition.n == ekf.n and ekf.m == 1 and _fits(ekf.n, ekf.p)
            and ekf.n >= 5):
        ekf.use_record_loop(None)
        return "numpy"
    rhs = np.array(transition._rhs, dtype=float)
    # the nonzero coefficients entry by entry, in the monomials' order (the loop's sparse sum)
    by_entry = transition._coefficients.T  # (n * n, monomials)
    entries, monomials = np.nonzero(by_entry)  # sorted by entry, then by monomial
    entry = np.searchsorted(entries, np.arange(by_entry.shape[0] + 1)).astype(np.intp)
    coefficient = _c(by_entry[entries, monomials])
    monomial = monomials.astype(np.intp)
    H, R, Q = _c(fused.H), _c(ekf.R), _c(ekf.Q)

    def loop(u, y, x, P):
        if ekf.transition is not transition:  # changed after the hand-over: numpy's loop
            ekf.use_record_loop(None)
            return fused.run(u, y, x, P)
        N, n = y.shape[0], ekf.n
        X, Pd, x_next = np.empty((N, n)), np.empty((N, n)), np.empty(n)
        singular = _loops.ekf_robot_loop(rhs, transition.h, transition.substeps, entry,
                                         monomial, coefficient, H, R, Q, _c(u), _c(y),
                                         _c(x), _c(P), X, Pd, x_next)
        if singular >= 0:
            raise DivergenceError("update: the innovation covariance H P H' + R is singular "
                                  "(a diverged covariance)")  # numpy's words
        return X, X.dot(fused._Ht), Pd, x_next

    ekf.use_record_loop(loop)
    return "compiled"


def use_kalman_loop(kf: SteadyStateKalmanFilter) -> str:
    """Give ``kf`` the compiled loop (the subset gains of samples with missing channels
    computed once per pattern, in their columns).

    Returns
    -------
    str
        ``"compiled"`` or ``"numpy"`` (see :func:`use_ts_loop`).
    """
    if not (compiled_enabled() and _fits(kf.n, kf.m, kf.p)):
        kf.use_record_loop(None)
        return "numpy"
    A, B, C, D = (_c(a) for a in (kf.A, kf.B, kf.C, kf.D))

    def loop(u, y, x, X, Y):
        # each sample's sampled channels as a bit mask, the masks present numbered
        codes = np.isfinite(y).astype(np.intp) @ (1 << np.arange(kf.p, dtype=np.intp))
        present = np.flatnonzero(np.bincount(codes, minlength=1 << kf.p))
        number = np.zeros(1 << kf.p, dtype=np.intp)
        number[present] = np.arange(present.size)
        gains = np.zeros((present.size, kf.n, kf.p))
        for g, code in enumerate(present.tolist()):
            sampled = (code >> np.arange(kf.p)) & 1 == 1
            if sampled.any():
                gains[g][:, sampled] = kf.subset_gain(sampled)
        x_next = np.empty(kf.n)
        _loops.kalman_loop(A, B, C, D, gains, number[codes], _c(u), _c(y), _c(x), X, Y,
                           x_next)
        return x_next

    kf.use_record_loop(loop)
    return "compiled"

