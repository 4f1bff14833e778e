"""The fault classes of the benchmark: what each is, whether the paper's Assumption 2 covers
it, and what an estimator's fault estimate is scored against (``docs/diagnosis.md``).

Assumption 2 of the paper: the faults are additive and piecewise constant. The fault
estimate is always scored against the *equivalent additive fault* ``f_true`` of the
record: the value that, added where the observer's model adds ``fa`` (before the gear)
or ``fs`` (to the faulty output), reproduces what the plant and the sensors did.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["CLASSES", "FaultClass", "fault_class"]


@dataclass(frozen=True)
class FaultClass:
    """One fault class: its name, a title, Assumption 2, and the scoring reference."""

    name: str
    title: str
    within_assumption_2: bool
    scored_against: str


CLASSES: dict[str, FaultClass] = {c.name: c for c in (
    FaultClass("none", "fault-free", True, "0 (every alarm is false)"),
    FaultClass("offset_actuator", "actuator offset (step)", True, "the step, fa = m"),
    FaultClass("offset_sensor", "sensor offset (step)", True, "the step, fs = m"),
    FaultClass("drift_actuator", "actuator drift (ramp)", False, "the ramp, fa = m (t - t0) / d"),
    FaultClass("drift_sensor", "sensor drift (ramp)", False, "the ramp, fs = m (t - t0) / d"),
    FaultClass("gain_actuator", "actuator loss of effectiveness (gain)", False,
               "the equivalent additive fault fa = -a u"),
    FaultClass("gain_sensor", "sensor gain error", False,
               "the equivalent additive fault fs = e y (y the true output)"),
    FaultClass("precision_loss", "sensor precision loss (noise burst)", False,
               "the burst's samples, fs = sigma n_k (white: no estimator can follow it; "
               "detection is what counts)"),
    FaultClass("stuck", "stuck sensor", False,
               "the whole deviation of the frozen reading, fs = y_frozen - y"),
    FaultClass("intermittent_actuator", "intermittent actuator fault", True,
               "the on/off steps, fa = m while on (pieces may be shorter than a settle)"),
    FaultClass("intermittent_sensor", "intermittent sensor fault", True,
               "the on/off steps, fs = m while on"),
    FaultClass("simultaneous", "simultaneous actuator and sensor faults", True,
               "both steps, fa = m_a and fs = m_s at once (within Assumption 2 when both "
               "are steps)"),
    FaultClass("mixed", "several faults, not at once", True, "each fault's own reference"),
)}

_SINGLE = {"step": "offset", "ramp": "drift", "gain": "gain", "intermittent": "intermittent"}


def fault_class(faults: Sequence) -> str:
    """The class of a scenario's ``faults`` (a list of :class:`~testbed.scenario.FaultConfig`).

    ``"none"`` without faults; ``"simultaneous"`` when an actuator and a sensor episode
    overlap in time; ``"mixed"`` for several faults of different kinds or channels that
    do not overlap; else the one kind and channel (``"offset_actuator"``, ``"stuck"``, ...).
    """
    if not faults:
        return "none"
    act = [f for f in faults if f.channel == "actuator"]
    sen = [f for f in faults if f.channel == "sensor"]
    if any(a.start_s < s.end_s and s.start_s < a.end_s for a in act for s in sen):
        return "simultaneous"
    kinds = {(f.kind, f.channel) for f in faults}
    if len(kinds) > 1:
        return "mixed"
    kind, channel = kinds.pop()
    if kind == "noise":
        return "precision_loss"
    if kind == "stuck":
        return "stuck"
    return f"{_SINGLE[kind]}_{channel}"
