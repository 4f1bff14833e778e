"""Each estimator's search space, its trials' settings, and a member run with them.

The tunables come from the estimator's class (``tunables``, a mapping of names to
:class:`testbed.estimators.base.Tunable`, the estimator contract). The T-S observer's
(:class:`testbed.estimators.ts.TSObserver`) are its scenario's ``[observer]`` fields
``method``, ``beta`` and ``discretisation``; ``zoh`` is tried only with the methods that
allow it (:data:`EULER_ONLY`: the mean-value vertices and the Lipschitz constant need the
Euler model). A tune file's ``[space.<estimator>]`` narrows a tunable (a range
``{ low, high, log }`` or ``{ choices = [...] }``) or fixes it (a plain value).

A trial's settings reach a member as the scenario fields the runner reads: the T-S
observer's as ``observer.<setting>``; any other estimator runs as the member's only
baseline with ``[estimator_settings.<name>]`` set to them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from testbed.errors import BadInputError, TuneError
from testbed.scenario import Scenario, scenario_from_data

__all__ = ["EULER_ONLY", "Space", "apply_settings", "observer_fields", "search_space", "suggest"]

#: Methods whose gains need the Euler model (the mean-value vertices, the Lipschitz ell).
EULER_ONLY = ("meanvalue", "lipschitz")


@dataclass(frozen=True)
class Space:
    """One estimator's search space: its name (``estimators.<name>`` in the summary), the
    spec it was resolved from, the tuned tunables and the fixed settings."""

    name: str
    spec: str
    tunables: dict[str, Any]
    fixed: dict[str, Any]

    def describe(self) -> dict[str, str]:
        """Each setting's range or value as text (for tune.md and the provenance)."""
        out = {}
        for key, t in self.tunables.items():
            if t.choices is not None:
                out[key] = "one of " + ", ".join(map(str, t.choices))
            else:
                out[key] = f"[{t.low:g}, {t.high:g}]" + (" (log)" if t.log else "")
        out.update({k: f"fixed at {v!r}" for k, v in self.fixed.items()})
        return out


def _resolve(path: Path, est: str):
    from testbed.estimators.registry import resolve

    try:
        return resolve(est, relative_to=path)
    except BadInputError as exc:
        raise TuneError(f"{path}: estimators: {' '.join(str(exc).split())}") from None


def _override(path: Path, est: str, key: str, declared: Any, value: Any):
    """The tunable narrowed by ``[space.<est>].<key>``, or ``(None, value)`` if fixed."""
    from testbed.estimators.base import Tunable

    where = f"{path}: space.{est}.{key}"
    if not isinstance(value, dict):
        if declared.choices is not None and value not in declared.choices:
            raise TuneError(f"{where}: {value!r} is not one of {list(declared.choices)}")
        if declared.choices is None and not _number(value):
            raise TuneError(f"{where}: needs a number, got {value!r}")
        return None, value
    if declared.choices is not None:
        choices = value.get("choices")
        if set(value) != {"choices"} or not isinstance(choices, list) or not choices:
            raise TuneError(f"{where}: needs {{ choices = [...] }} (a non-empty list)")
        bad = [c for c in choices if c not in declared.choices]
        if bad:
            raise TuneError(f"{where}: {bad[0]!r} is not one of {list(declared.choices)}")
        return Tunable(choices=tuple(choices)), None
    if not {"low", "high"} <= set(value) <= {"low", "high", "log"}:
        raise TuneError(f"{where}: needs {{ low = .., high = .. }} (and optionally log)")
    low, high, log = value["low"], value["high"], value.get("log", declared.log)
    if not (_number(low) and _number(high) and low < high):
        raise TuneError(f"{where}: needs numbers low < high, got {low!r}, {high!r}")
    if log and low <= 0:
        raise TuneError(f"{where}: log = true needs low > 0")
    return Tunable(low=float(low), high=float(high), log=bool(log)), None


def _number(value: Any) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def search_space(path: Path, est: str, overrides: dict[str, Any]) -> Space:
    """The search space of estimator ``est`` (a spec of the tune file ``path``), narrowed
    by its ``[space.<est>]`` table ``overrides``.

    Raises
    ------
    TuneError
        The estimator cannot be resolved, declares nothing to tune, or ``[space.<est>]``
        names an unknown tunable or a bad range.
    """
    from testbed.estimators.registry import estimator_name

    cls = _resolve(path, est)
    name = estimator_name(cls)
    declared = dict(getattr(cls, "tunables", {}) or {})
    tunables, fixed = dict(declared), {}
    for key, value in overrides.items():
        if key not in declared:
            raise TuneError(f"{path}: space.{est}.{key}: unknown tunable (known: "
                            f"{', '.join(declared) or 'none'})")
        narrowed, value = _override(path, est, key, declared[key], value)
        if narrowed is None:
            del tunables[key]
            fixed[key] = value
        else:
            tunables[key] = narrowed
    if name == "ts":  # the weights of a method no trial can choose never apply
        methods = ({fixed["method"]} if "method" in fixed
                   else set(tunables["method"].choices) if "method" in tunables else set())
        tunables = {k: t for k, t in tunables.items()
                    if "." not in k or k.split(".")[0] in methods}
    if not tunables:
        raise TuneError(f"{path}: estimators: {est} has no tunable setting left to tune")
    return Space(name=name, spec=_absolute(path.parent, est), tunables=tunables,
                 fixed=fixed)


def _absolute(folder: Path, est: str) -> str:
    """``file.py:Class`` with the file made absolute (members live elsewhere)."""
    module, sep, attr = est.rpartition(":")
    if sep and module.endswith(".py") and not Path(module).is_absolute():
        return f"{(folder / module).resolve()}:{attr}"
    return est


def suggest(trial, space: Space) -> dict[str, Any]:
    """The settings of an Optuna trial: each tunable suggested in declaration order, the
    fixed ones added; the T-S ``discretisation`` only for methods that allow ``zoh``, and
    a T-S ``<method>.<key>`` (a weight of that method's table) only when ``method`` is
    ``<method>``."""
    settings: dict[str, Any] = {}
    for key, t in space.tunables.items():
        method = settings.get("method", space.fixed.get("method"))
        if space.name == "ts" and key == "discretisation" and method in EULER_ONLY:
            settings[key] = "euler"
            continue
        if space.name == "ts" and "." in key and key.split(".")[0] != method:
            continue
        if t.choices is not None:
            settings[key] = trial.suggest_categorical(key, list(t.choices))
        else:
            settings[key] = trial.suggest_float(key, t.low, t.high, log=t.log)
    fixed = {k: v for k, v in space.fixed.items()
             if space.name != "ts" or "." not in k or k.split(".")[0] == method}
    return {**settings, **fixed}


def observer_fields(observer: dict[str, Any], settings: dict[str, Any]) -> dict[str, Any]:
    """The ``[observer]`` table ``observer`` with the T-S ``settings``: a key
    ``<table>.<key>`` (a tunable of :class:`testbed.estimators.ts.TSObserver`) sets that
    key of ``[observer.<table>]``, any other key the field itself."""
    out = dict(observer)
    for key, value in settings.items():
        table, dot, sub = key.partition(".")
        if dot:
            out[table] = {**(out.get(table) or {}), sub: value}
        else:
            out[key] = value
    return out


def apply_settings(scenario: Scenario, space: Space, settings: dict[str, Any]) -> Scenario:
    """The member ``scenario`` run with ``settings`` for the estimator of ``space``.

    The T-S observer: ``observer.<key> = value`` (its baselines removed: only its own
    metrics are scored). Another estimator: the member's only baseline, with
    ``[estimator_settings.<name>]`` = ``settings``; its spec made absolute when it is a
    file (``file.py:Class`` was relative to the tune file).
    """
    data = scenario.model_dump(mode="json", exclude={"path"})
    if space.name == "ts":
        data["observer"] = observer_fields(data["observer"], settings)
        data["baselines"] = []
    else:
        data["baselines"] = [space.spec]
        data["estimator_settings"] = {space.name: dict(settings)}
    return scenario_from_data(data, scenario.path)
