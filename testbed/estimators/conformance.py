"""Does an estimator keep the contract? :func:`check` runs it on a short nominal record.

The record: the shipped robot's nominal model (``mjcf/flexible_joint_robot.xml``),
``T = 0.012 s``, outputs motor angle, link angle (+ ``fs``) and motor velocity with a
little noise, an input of two sines, an actuator step and a sensor step, and 10 % of the
samples dropped (NaN), simulated with the EKF's RK4 map (:func:`~testbed.estimators.ekf.
rk4_step`).  :func:`check` reports one line per problem found:

* it cannot be built from an :class:`~testbed.estimators.base.EstimatorContext` (with
  its default settings), or its ``tunables`` are not :class:`Tunable` of its settings;
* ``reset`` does not return ``x_{0|-1}`` of shape ``(4 + nf,)``; ``run`` does not return
  ``(N, 4 + nf)``, or returns NaN or inf (on dropped samples too);
* ``run`` differs from the ``reset`` + ``step`` loop (relative 1e-9);
* the information pattern: the estimate of sample ``k`` changes when ``y_k`` is changed
  (it may use ``y_0 .. y_{k-1}`` only);
* it is not deterministic (two runs of one instance, or of two instances, differ).

Public as ``testbed.estimators.check``.
"""

from __future__ import annotations

import inspect

import numpy as np

from testbed.estimators.base import EstimatorContext, Tunable
from testbed.estimators.ekf import rk4_step
from testbed.estimators.registry import estimator_name, make, resolve, setting_names
from testbed.robot.parameters import RobotParameters
from testbed.robot.ts_model import robot_ts_model
from testbed.scenario import ROBOT_MJCF

__all__ = [
    "check",
    "conformance_record",
]

_T = 0.012
_N = 300
_OUTPUTS = ("motor_angle", "link_angle", "motor_velocity")
_NOISE = np.array([1e-4, 1e-4, 1e-3])
#: The sample whose output is changed to test the information pattern.
_PROBE = 150
#: Tolerance of "run equals the reset + step loop" (relative to the estimate's size).
_LOOP_RTOL = 1e-9


def conformance_record(seed: int = 0) -> tuple[EstimatorContext, np.ndarray, np.ndarray]:
    """The context, ``u`` (N, 1) and ``y`` (N, 3) :func:`check` runs an estimator on."""
    params = RobotParameters.from_mjcf(ROBOT_MJCF)
    model = robot_ts_model(params, _T, outputs=_OUTPUTS, sensor_fault_output="link_angle")
    context = EstimatorContext(sample_time=_T, params=params, model=model, outputs=_OUTPUTS,
                               sensor_fault_output="link_angle", fault_names=("fa", "fs"),
                               noise_std=_NOISE.copy(), quantisation=np.zeros(3),
                               initial_estimate=np.zeros(6))
    rng = np.random.default_rng(seed)
    t = np.arange(_N) * _T
    u = (0.5 * np.sin(1.1 * t) + 0.2 * np.sin(3.7 * t))[:, None]
    fa, fs = np.where(t >= 1.0, 0.3, 0.0), np.where(t >= 2.0, 0.05, 0.0)
    x, y = np.zeros(4), np.empty((_N, 3))
    for k in range(_N):
        y[k] = [x[0], x[1] + fs[k], x[2]]
        x = rk4_step(params, x, u[k, 0], fa[k], _T)[0]
    y += rng.standard_normal(y.shape) * _NOISE
    y[rng.random(_N) < 0.1] = np.nan
    y[_PROBE] = np.where(np.isnan(y[_PROBE]), 0.0, y[_PROBE])  # the probe is sampled
    return context, u, y


def _run(est, u, y, n_state: int, label: str, problems: list[str]) -> np.ndarray | None:
    """``est.run(u, y)`` as a float (N, n) array, or None with the problem recorded."""
    try:
        x = np.asarray(est.run(u.copy(), y.copy()), dtype=float)
    except Exception as exc:  # a user's estimator: whatever it raises is the finding
        problems.append(f"{label}: run raised {type(exc).__name__}: {exc}")
        return None
    if x.shape != (u.shape[0], n_state):
        problems.append(f"{label}: run returned shape {x.shape}, expected "
                        f"({u.shape[0]}, {n_state}) (rows x_{{k|k-1}} = [thm, thl, wm, wl, "
                        "fa, fs])")
        return None
    if not np.isfinite(x).all():
        k = int(np.argmin(np.isfinite(x).all(axis=1)))
        problems.append(f"{label}: run returned NaN or inf (first at sample {k}; 10 % of "
                        "the samples are dropped: NaN in y)")
    return x


def _loop(est, u, y, n_state: int, problems: list[str]) -> np.ndarray | None:
    """The ``reset`` + ``step`` loop, or None with the problem recorded."""
    try:
        x = np.asarray(est.reset(), dtype=float)
        if x.shape != (n_state,):
            problems.append(f"reset returned shape {x.shape}, expected ({n_state},)")
            return None
        out = np.empty((u.shape[0], n_state))
        for k in range(u.shape[0]):
            out[k] = x
            x = np.asarray(est.step(u[k].copy(), y[k].copy()), dtype=float).reshape(n_state)
    except Exception as exc:
        problems.append(f"reset/step raised {type(exc).__name__}: {exc}")
        return None
    return out


def _tunable_problems(cls: type) -> list[str]:
    names, anything = setting_names(cls)
    problems = []
    for key, tunable in (getattr(cls, "tunables", {}) or {}).items():
        if not isinstance(tunable, Tunable):
            problems.append(f"tunables.{key}: not a Tunable (got {type(tunable).__name__})")
        elif key.split(".")[0] not in names and not anything:  # "table.key": a table's
            problems.append(f"tunables.{key}: not a keyword setting of __init__")
    return problems


def _pattern_problems(make_new, x, u, y, n_state: int) -> list[str]:
    """The estimate of sample ``k`` must not change when ``y_k`` changes."""
    problems: list[str] = []
    y2 = y.copy()
    y2[_PROBE] += np.array([0.05, 0.05, 0.5])
    x2 = _run(make_new(), u, y2, n_state, "with y_k changed", problems)
    if x2 is not None and not np.array_equal(x2[: _PROBE + 1], x[: _PROBE + 1]):
        k = int(np.argmax(np.any(x2[: _PROBE + 1] != x[: _PROBE + 1], axis=1)))
        problems.append(f"information pattern: changing y_{_PROBE} changed the estimate of "
                        f"sample {k} (sample k may use y_0 .. y_(k-1) only: return "
                        "x_{k|k-1})")
    return problems


def check(cls_or_spec, settings: dict | None = None) -> list[str]:
    """Check an estimator against the contract (module docstring) on a short record.

    Parameters
    ----------
    cls_or_spec : type or str
        An estimator class, or a spec :func:`~testbed.estimators.registry.resolve` takes.
    settings : dict, optional
        Keyword settings to build it with (default: its defaults).

    Returns
    -------
    list of str
        One line per problem; empty when it conforms.
    """
    try:
        cls = cls_or_spec if inspect.isclass(cls_or_spec) else resolve(cls_or_spec)
    except ValueError as exc:
        return [str(exc)]
    context, u, y = conformance_record()
    n = context.n_state

    def make_new():
        return make(cls, context, settings)

    try:
        est = make_new()
    except Exception as exc:  # the finding is that it cannot be built
        return [f"{estimator_name(cls)}: cannot be built from a context: "
                f"{type(exc).__name__}: {exc}"]
    problems = _tunable_problems(cls)
    x = _run(est, u, y, n, "run", problems)
    loop = _loop(est, u, y, n, problems)
    if x is None:
        return problems
    scale = float(np.nanmax(np.abs(x), initial=1.0))
    if loop is not None and not np.allclose(loop, x, rtol=_LOOP_RTOL, atol=_LOOP_RTOL * scale,
                                            equal_nan=True):
        problems.append(f"run differs from the reset + step loop by "
                        f"{np.nanmax(np.abs(loop - x)):.3g} (they must be equal)")
    again = _run(est, u, y, n, "second run", problems)
    fresh = _run(make_new(), u, y, n, "second instance", problems)
    for label, other in (("a second run", again), ("a second instance", fresh)):
        if other is not None and not np.array_equal(other, x, equal_nan=True):
            problems.append(f"not deterministic: {label} on the same record differs")
    return problems + _pattern_problems(make_new, x, u, y, n)
