"""The detection sections of ``summary.json`` (present only for a scenario with ``[detection]``).

``estimators.<name>.detection`` is :class:`DetectionSummary` (the scores of
:func:`testbed.diagnosis.scoring.score_alarms`), and the top-level ``detection`` is
:class:`DetectionSettings` (the rule, where the thresholds come from, the verdict).
Definitions: ``docs/diagnosis.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from testbed.scenario.faults import FAULT_KINDS
from testbed.typed_json import JsonSection

__all__ = ["DetectionEvent", "DetectionSettings", "DetectionSummary"]


@dataclass
class DetectionEvent(JsonSection):
    """One fault episode as one estimator's alarms saw it.

    ``delay_s``: from the onset to the first alarm raised in the episode's attribution
    interval (None: missed); ``first_alarm``: the channels raised then; ``isolated``: the
    faulty channel is among them and none of them is a channel without a fault then;
    ``isolation_delay_s``: from the onset to the first alarm of the faulty channel itself;
    ``wrong_channel``: channels alarmed during the episode with no fault of their own;
    ``clear_s``: from the fault's end until its channel's alarm is off (None: never,
    before the channel's next episode or the run's end).
    """

    name: str
    kind: Literal[FAULT_KINDS]
    onset_s: float
    end_s: float
    detected: bool
    delay_s: float | None
    first_alarm: list[str]
    isolated: bool | None
    isolation_delay_s: float | None
    continuing: bool
    wrong_channel: list[str]
    clear_s: float | None


@dataclass
class DetectionSummary(JsonSection):
    """One estimator's detection over the run (``estimators.<name>.detection``).

    ``false_alarms``: runs of alarm over the fault-free samples (outside every fault's
    window plus ``clear_allowance_s``, after ``arm_after_s``); ``fault_free_s`` their
    duration; ``false_alarms_per_hour = false_alarms / fault_free_s * 3600``.
    """

    thresholds: dict[str, float]
    events: list[DetectionEvent]
    detected: int
    missed: int
    isolated: int
    false_alarms: int
    false_alarms_by_channel: dict[str, int]
    fault_free_s: float
    false_alarms_per_hour: float | None


@dataclass
class DetectionSettings(JsonSection):
    """The scenario's ``[detection]`` as run (the top-level ``detection`` of the summary).

    ``thresholds_file``: the calibrated file the thresholds come from (None: all given in
    the scenario); ``calibration``: that file's provenance; ``judged``: the estimators the
    detection bounds judged; ``passed``: whether they held (None: no bound set).
    """

    statistic: str
    persistence: int
    cusum_drift: dict[str, float]
    cusum_cap: float | None
    arm_after_s: float
    clear_allowance_s: float
    thresholds_file: str | None
    calibration: dict[str, Any] | None
    judged: list[str]
    max_missed: int | None
    max_false_alarms: int | None
    max_delay_s: float | None
    passed: bool | None = field(metadata={"key": "pass"})
    failure: str | None
