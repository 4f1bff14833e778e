"""Estimators by name: the shipped ones, ``module:Class``, ``file.py:Class``, entry points.

A spec (a scenario's ``baselines`` entry) is resolved by :func:`resolve`, in this order:

1. a shipped name, :data:`SHIPPED` (``ts``, ``ekf``, ``kalman``, ``ekf_rule``,
   ``kalman_rule``);
2. ``file.py:Class``: a Python file, relative to the scenario file (``relative_to``);
3. ``package.module:Class``: a module on the Python path;
4. a name in the entry-point group ``testbed.estimators`` (an installed package's
   ``[project.entry-points."testbed.estimators"]``).

The class is then built by :func:`make` with an :class:`~testbed.estimators.base.
EstimatorContext` and its settings (checked against its ``__init__``: an unknown key is
bad input), and run over a record by :func:`run_estimator`, which times it, checks what
it returned (shape, NaN) and turns it into an :class:`~testbed.estimators.base.
EstimatorTrace`.  An estimator's name in a run (its key in ``summary.json``, the record
and the recording) is its class's ``name`` (default: the class name in lower case).
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import importlib.util
import inspect
import re
import sys
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from testbed.estimators.base import (
    N_MECH,
    EstimatorContext,
    EstimatorError,
    EstimatorFailure,
    EstimatorTrace,
    nominal_descriptor,
    time_estimator,
)
from testbed.estimators.ekf import EKF, EKFRule
from testbed.estimators.kalman import Kalman, KalmanRule
from testbed.estimators.ts import TSObserver

__all__ = [
    "ENTRY_POINT_GROUP",
    "SHIPPED",
    "estimator_name",
    "make",
    "resolve",
    "run_estimator",
    "setting_names",
]

#: The estimators shipped with the testbed, by name (``*_rule``: the untuned noise rule,
#: whatever tuned settings file is shipped for ``ekf`` / ``kalman``).
SHIPPED: dict[str, type] = {"ts": TSObserver, "ekf": EKF, "kalman": Kalman,
                            "ekf_rule": EKFRule, "kalman_rule": KalmanRule}
#: The entry-point group an installed package registers its estimators in.
ENTRY_POINT_GROUP = "testbed.estimators"

_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_REQUIRED = ("reset", "step", "run")


def _load_file(path: Path, spec: str):
    """The module of a Python file, imported once per file (by its resolved path)."""
    key = "testbed_user_estimator_" + hashlib.sha1(str(path).encode()).hexdigest()[:12]
    if key in sys.modules:
        return sys.modules[key]
    if not path.is_file():
        raise EstimatorError(f"{spec}: no such file {path}")
    module_spec = importlib.util.spec_from_file_location(key, path)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[key] = module
    try:
        module_spec.loader.exec_module(module)
    except Exception as exc:  # a user's file: any error is bad input, named
        del sys.modules[key]
        raise EstimatorError(f"{spec}: cannot import {path}: {type(exc).__name__}: "
                             f"{exc}") from None
    return module


def _load_module(name: str, spec: str):
    try:
        return importlib.import_module(name)
    except Exception as exc:  # ImportError, or any error the module raises on import
        raise EstimatorError(f"{spec}: cannot import module {name!r}: "
                             f"{type(exc).__name__}: {exc}") from None


def _entry_point(spec: str):
    matches = [ep for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)
               if ep.name == spec]
    if not matches:
        return None
    try:
        return matches[0].load()
    except Exception as exc:
        raise EstimatorError(f"{spec}: entry point {matches[0].value!r} of group "
                             f"{ENTRY_POINT_GROUP!r} cannot be loaded: "
                             f"{type(exc).__name__}: {exc}") from None


def _checked_class(obj, spec: str) -> type:
    """``obj`` if it is an estimator class (protocol methods, a valid name)."""
    if not inspect.isclass(obj):
        raise EstimatorError(f"{spec}: not an estimator class (got {type(obj).__name__})")
    missing = [m for m in _REQUIRED if not callable(getattr(obj, m, None))]
    if missing:
        raise EstimatorError(f"{spec}: not an estimator class: no {', '.join(missing)} "
                             "method (see docs/estimators.md)")
    tunables = getattr(obj, "tunables", {})
    if not isinstance(tunables, Mapping):
        raise EstimatorError(f"{spec}: tunables must be a mapping of name to Tunable")
    name = estimator_name(obj)
    if not _NAME.match(name):
        raise EstimatorError(f"{spec}: the estimator's name {name!r} must be a letter then "
                             "letters, digits or '_'")
    return obj


def resolve(spec: str, *, relative_to: Path | None = None) -> type:
    """The estimator class a spec names (module docstring for the forms).

    Parameters
    ----------
    spec : str
        ``"ekf"``, ``"mypkg.mod:Class"``, ``"file.py:Class"`` or an entry point's name.
    relative_to : Path, optional
        The scenario file (or its folder) a ``file.py`` is relative to; default: the
        working directory.

    Raises
    ------
    EstimatorError
        Unknown, not importable, or not an estimator class (the spec named).
    """
    if not isinstance(spec, str) or not spec.strip():
        raise EstimatorError(f"{spec!r}: an estimator spec must be a non-empty string")
    if spec in SHIPPED:
        return SHIPPED[spec]
    if ":" in spec:
        where, _, attr = spec.rpartition(":")
        if where.endswith(".py"):
            base = Path(".") if relative_to is None else Path(relative_to)
            base = base.parent if base.suffix == ".toml" or base.is_file() else base
            module = _load_file((base / where).resolve(), spec)
        else:
            module = _load_module(where, spec)
        if not hasattr(module, attr):
            raise EstimatorError(f"{spec}: {where} has no {attr!r}")
        return _checked_class(getattr(module, attr), spec)
    found = _entry_point(spec)
    if found is None:
        raise EstimatorError(f"{spec}: unknown estimator; expected one of {sorted(SHIPPED)}, "
                             f"'module:Class', 'file.py:Class' or an entry point of group "
                             f"{ENTRY_POINT_GROUP!r}")
    return _checked_class(found, spec)


def estimator_name(cls: type) -> str:
    """An estimator's name in a run: its ``name`` attribute, else its class name lowered."""
    name = getattr(cls, "name", None)
    return name if isinstance(name, str) and name else cls.__name__.lower()


def setting_names(cls: type) -> tuple[tuple[str, ...], bool]:
    """The keyword settings ``cls.__init__`` accepts after the context, and whether it
    takes any (``**settings``)."""
    params = list(inspect.signature(cls.__init__).parameters.values())[2:]  # self, context
    names = tuple(p.name for p in params
                  if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD))
    return names, any(p.kind == p.VAR_KEYWORD for p in params)


def _check_settings(cls: type, settings: Mapping, field: str) -> None:
    names, anything = setting_names(cls)
    for key in settings:
        if key not in names and not anything:
            raise EstimatorError(f"{field}.{key}: unknown setting of {estimator_name(cls)}; "
                                 f"expected one of {list(names)}")


def make(spec: str | type, context: EstimatorContext, settings: Mapping | None = None, *,
         relative_to: Path | None = None, field: str | None = None):
    """Resolve ``spec`` and build it: ``cls(context, **settings)``.

    Parameters
    ----------
    spec : str or type
        As :func:`resolve` takes, or an estimator class.
    context : EstimatorContext
    settings : mapping, optional
        Keyword settings (e.g. a scenario's ``[estimator_settings.<name>]``).
    relative_to : Path, optional
        See :func:`resolve`.
    field : str, optional
        How to name the settings in messages (default ``estimator_settings.<name>``).

    Raises
    ------
    EstimatorError
        A bad spec, an unknown setting, or a setting the class refuses (ValueError,
        TypeError from its constructor).
    """
    cls = spec if inspect.isclass(spec) else resolve(spec, relative_to=relative_to)
    if inspect.isclass(spec):
        _checked_class(cls, cls.__name__)
    name = estimator_name(cls)
    field = field or f"estimator_settings.{name}"
    settings = dict(settings or {})
    _check_settings(cls, settings, field)
    try:
        return cls(context, **settings)
    except (ValueError, TypeError) as exc:
        if isinstance(exc, EstimatorError):
            raise
        raise EstimatorError(f"{field}: {name} refuses its settings: {exc}") from None


def _check_estimate(name: str, x, n_samples: int, n_state: int) -> np.ndarray:
    """What ``run`` returned, as a finite float (N, 4 + nf) array."""
    try:
        x = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise EstimatorFailure(f"estimator {name}: run returned no array of numbers "
                               f"({exc})") from None
    if x.shape != (n_samples, n_state):
        raise EstimatorFailure(f"estimator {name}: run returned shape {x.shape}, expected "
                               f"({n_samples}, {n_state})")
    finite = np.isfinite(x).all(axis=1)
    if not finite.all():
        k = int(np.argmin(finite))
        what = "no finite value" if not np.isfinite(x).any() else "NaN or inf"
        raise EstimatorFailure(f"estimator {name}: run returned {what} (first at sample "
                               f"{k})")
    return x


def run_estimator(est, u: np.ndarray, y: np.ndarray, context: EstimatorContext
                  ) -> EstimatorTrace:
    """Run an estimator over a record and return its :class:`EstimatorTrace`.

    Timed: the wall time of ``est.run(u, y)`` per sample.  ``z_est`` and ``y_pred`` come
    from ``est.descriptor(x, u)`` when it has one, else from the nominal model
    (:func:`~testbed.estimators.base.nominal_descriptor`).

    Raises
    ------
    EstimatorFailure
        The estimator raised, or returned the wrong shape, NaN or inf (one line naming it
        and the first such sample); nothing else of the run is touched.
    """
    name = estimator_name(type(est))
    u = np.asarray(u, dtype=float)
    n = u.shape[0]
    try:
        x, cost = time_estimator(lambda: est.run(u, y), n)
    except Exception as exc:  # whatever a user's estimator raises is its failure
        raise EstimatorFailure(f"estimator {name} raised {type(exc).__name__}: "
                               f"{exc}") from None
    x = _check_estimate(name, x, n, context.n_state)
    describe = getattr(est, "descriptor", None)
    try:
        z_est, y_pred = (describe(x, u) if callable(describe)
                         else nominal_descriptor(context, x, u))
    except Exception as exc:
        raise EstimatorFailure(f"estimator {name}: descriptor raised "
                               f"{type(exc).__name__}: {exc}") from None
    settings = getattr(est, "effective_settings", None)
    source = getattr(est, "settings_source", None)
    loop = getattr(est, "loop", None)
    return EstimatorTrace(name=name, z_est=np.asarray(z_est, dtype=float),
                          f_est=x[:, N_MECH:], y_pred=np.asarray(y_pred, dtype=float),
                          cost_per_sample_us=cost,
                          settings=dict(settings) if isinstance(settings, Mapping) else None,
                          settings_source=source if isinstance(source, str) else None,
                          loop=loop if isinstance(loop, str) else None)
