"""Every entity path of a run's recording, and the timelines: one definition for the log
and the layout.

::

    plant/state/<state>                  true descriptor state (MuJoCo)
    observer/state/<state>               T-S observer's estimate
    fault/injected/<fault>               injected fault, as the observer should see it
    observer/fault/<fault>               T-S observer's fault estimate
    error/state/<state>                  T-S estimate - true
    error/fault/<fault>                  T-S estimate - true
    estimate/<baseline>/state/<state>    a baseline's estimate (``record.baselines``)
    estimate/<baseline>/fault/<fault>    a baseline's fault estimate
    error/<baseline>/state/<state>       the baseline's estimate - true
    error/<baseline>/fault/<fault>       the baseline's estimate - true
    plant/output/<output>                measured output y (gaps where a sample was dropped)
    observer/output/<output>             output estimate y_est
    residual/<output>                    y_est - y (gaps where y is NaN)
    weights/true/rule_<i>                rule weights from the true state
    weights/estimate/rule_<i>            rule weights from the estimate (what the observer uses)
    input/<input>                        applied input u
    events                               fault onsets and ends (text log)
    meta                                 run metadata (markdown)
    robot/<body>/<geom>                  MuJoCo geometry, body poses per sample
    control/<run>/...                    [control]: each closed loop (recording/control.py)
"""

from __future__ import annotations

from typing import Literal

import rerun as rr

from testbed.run.record import RunRecord

__all__ = [
    "EVENTS_PATH",
    "META_PATH",
    "ROBOT_PATH",
    "SAMPLE_TIMELINE",
    "SIM_TIMELINE",
    "TS_ESTIMATOR",
    "alarm_path",
    "entity_path",
    "error_path",
    "estimate_path",
    "estimators",
    "input_path",
    "output_path",
    "residual_path",
    "true_path",
    "weights_path",
]

SIM_TIMELINE = "sim_time"
"""Duration timeline carrying the simulation time ``t[k]`` in seconds."""

SAMPLE_TIMELINE = "sample"
"""Sequence timeline carrying the observer sample index ``k``."""

META_PATH = "meta"
"""Static markdown document with the run's metadata."""

EVENTS_PATH = "events"
"""Text log of fault onsets and ends."""

ROBOT_PATH = "robot"
"""Root of the 3D view: ``robot/<body>/<geom>``."""


def entity_path(*parts: str) -> str:
    """Join unescaped path parts into one Rerun entity path.

    Parameters
    ----------
    *parts : str
        Path components, e.g. ``("plant", "state", "motor_angle")``. Each part is escaped
        with :func:`rerun.escape_entity_path_part`, so a signal name may hold spaces or
        slashes without splitting the path.

    Returns
    -------
    str
        The entity path, e.g. ``"plant/state/motor_angle"``.
    """
    return "/".join(rr.escape_entity_path_part(str(p)) for p in parts)


TS_ESTIMATOR = "ts"
"""Name of the paper's T-S observer among the estimators (``summary.json``'s
``estimators.ts``); its estimates and errors keep their historical paths."""

_KINDS = ("state", "fault")
_RESERVED_ESTIMATOR_NAMES = (TS_ESTIMATOR, *_KINDS)


def estimators(record: RunRecord) -> list[str]:
    """The estimators a record holds: the T-S observer first, then its baselines.

    Parameters
    ----------
    record : RunRecord
        The run; only ``baselines`` is read (its keys, in insertion order).

    Returns
    -------
    list of str
        ``["ts", *record.baselines]``, e.g. ``["ts", "ekf", "kalman"]``.

    Raises
    ------
    ValueError
        If a baseline is named ``"ts"``, ``"state"`` or ``"fault"`` (its paths would be
        mistaken for the T-S observer's).
    """
    reserved = [name for name in record.baselines if name in _RESERVED_ESTIMATOR_NAMES]
    if reserved:
        raise ValueError(f"RunRecord.baselines: {reserved[0]!r} is reserved "
                         f"(names {list(_RESERVED_ESTIMATOR_NAMES)} are not baselines)")
    return [TS_ESTIMATOR, *record.baselines]


def _check_kind(kind: str) -> None:
    if kind not in _KINDS:
        raise ValueError(f"kind must be one of {list(_KINDS)}, got {kind!r}")


def estimate_path(estimator: str, kind: str, name: str) -> str:
    """Entity path of one estimator's estimate of one state or fault.

    Parameters
    ----------
    estimator : str
        ``"ts"`` (the T-S observer) or a baseline's name (``"ekf"``, ``"kalman"``).
    kind : {"state", "fault"}
    name : str
        The state or fault name, e.g. ``"link_angle"`` or ``"fa"``.

    Returns
    -------
    str
        ``observer/<kind>/<name>`` for the T-S observer, ``estimate/<estimator>/<kind>/<name>``
        for a baseline.
    """
    _check_kind(kind)
    if estimator == TS_ESTIMATOR:
        return entity_path("observer", kind, name)
    return entity_path("estimate", estimator, kind, name)


def error_path(estimator: str, kind: str, name: str) -> str:
    """Entity path of one estimator's error (estimate - true) on one state or fault.

    Returns
    -------
    str
        ``error/<kind>/<name>`` for the T-S observer, ``error/<estimator>/<kind>/<name>``
        for a baseline (parameters as :func:`estimate_path`).
    """
    _check_kind(kind)
    if estimator == TS_ESTIMATOR:
        return entity_path("error", kind, name)
    return entity_path("error", estimator, kind, name)




def alarm_path(estimator: str, fault: str) -> str:
    """Entity path of one estimator's alarm on one fault channel (``alarm/<est>/<fault>``):
    a bar at a fixed height while the alarm is on, a gap while it is off."""
    return entity_path("alarm", estimator, fault)


def true_path(kind: str, name: str) -> str:
    """Entity path of the true state (``plant/state/<name>``) or the injected fault
    (``fault/injected/<name>``), ``kind`` ``"state"`` or ``"fault"``."""
    _check_kind(kind)
    if kind == "state":
        return entity_path("plant", "state", name)
    return entity_path("fault", "injected", name)


def output_path(source: Literal["measured", "estimate"], name: str) -> str:
    """Entity path of a measured output (``plant/output/<name>``) or the T-S observer's
    output estimate (``observer/output/<name>``)."""
    return entity_path("plant" if source == "measured" else "observer", "output", name)


def residual_path(name: str) -> str:
    """Entity path of the output residual ``y_est - y`` of output ``name``."""
    return entity_path("residual", name)


def weights_path(source: Literal["true", "estimate"], rule: str | None = None) -> str:
    """Entity path of the rule weights from the true state or from the estimate
    (``weights/<source>/<rule>``; without ``rule``, the folder of every rule)."""
    return entity_path("weights", source, *([] if rule is None else [rule]))


def input_path(name: str) -> str:
    """Entity path of the applied input ``name``."""
    return entity_path("input", name)
