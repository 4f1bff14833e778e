"""Step 7 of a run with ``[detection]``: every estimator's alarms, their scores, the verdict.

The pipeline (:func:`testbed.run.pipeline.run_scenario`) calls :func:`detect_run` after the
metrics; without ``[detection]`` it is never called and the run's outputs are unchanged.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from testbed.errors import BadInputError
from testbed.run.record import RunRecord
from testbed.run.summary_detection import DetectionSettings
from testbed.scenario import REPO_ROOT, Scenario, detection_thresholds
from testbed.scenario.detection import load_thresholds_file

__all__ = ["CALIBRATION_KEYS", "DetectionOutcome", "detect_run"]

#: The keys of a thresholds file's provenance that the summary repeats.
CALIBRATION_KEYS = ("calibration_file", "method", "target_false_alarms_per_hour",
                    "fault_free_hours", "windows", "window_s", "date")


@dataclass(frozen=True)
class DetectionOutcome:
    """What detection adds to a run: per estimator its scores and alarms, and the settings."""

    scores: dict[str, dict]
    alarms: dict[str, np.ndarray]
    settings: DetectionSettings

    def apply(self, estimators: dict[str, dict], verdict, record: RunRecord):
        """The run's estimator metrics with each one's ``detection``, the verdict with the
        detection bounds (a failed bound fails the run, its reason unless one came first),
        and the alarms put into ``record``; returns ``(estimators, verdict)``."""
        merged = {name: {**m, "detection": self.scores[name]} for name, m in estimators.items()}
        if self.settings.passed is False:
            verdict = replace(verdict, passed=False,
                              failure=verdict.failure or self.settings.failure)
        record.alarms = self.alarms
        record.alarm_thresholds = {name: dict(s["thresholds"]) for name, s in self.scores.items()}
        return merged, verdict


def _display(path: Path | None) -> str | None:
    if path is None:
        return None
    try:
        return str(path.resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


def detect_run(scenario: Scenario, record: RunRecord, baselines: Mapping[str, object]
               ) -> DetectionOutcome:
    """Alarms of the T-S observer (``record.f_est``) and every baseline (name -> its
    :class:`~testbed.estimators.base.EstimatorTrace`) by the scenario's ``[detection]``
    with its calibrated thresholds, scored on the record's fault windows, and the
    detection bounds judged.

    Raises
    ------
    BadInputError
        The thresholds cannot be resolved (checked when the scenario was loaded already).
    """
    from testbed.diagnosis import judge_detection, run_detection  # [detection] runs only

    cfg = scenario.detection
    if cfg is None:
        raise ValueError("detect_run: the scenario has no [detection]")
    estimates = {"ts": record.f_est, **{name: tr.f_est for name, tr in baselines.items()}}
    thresholds, path = detection_thresholds(scenario, list(estimates))
    scores, alarm_arrays = run_detection(cfg, thresholds, record.t, estimates, record.windows,
                                         record.fault_names)
    judged = list(cfg.judge or [scenario.bounds.judge])
    unknown = [name for name in [*judged, *cfg.threshold] if name not in estimates]
    if unknown:
        raise BadInputError(f"{scenario.path}: detection: {unknown[0]!r} is not an estimator "
                            f"of this run (one of {', '.join(estimates)})")
    passed, failure = judge_detection(cfg, scores, scenario.bounds.judge)
    provenance = load_thresholds_file(path).provenance if path is not None else None
    settings = DetectionSettings(
        statistic=cfg.statistic, persistence=cfg.persistence,
        cusum_drift=dict(cfg.cusum_drift),
        cusum_cap=cfg.cusum_cap if cfg.statistic == "cusum" else None,
        arm_after_s=cfg.arm_after_s,
        clear_allowance_s=cfg.clear_allowance_s, thresholds_file=_display(path),
        calibration=None if provenance is None
        else {k: provenance[k] for k in CALIBRATION_KEYS if k in provenance},
        judged=judged, max_missed=cfg.max_missed, max_false_alarms=cfg.max_false_alarms,
        max_delay_s=cfg.max_delay_s, passed=passed if cfg.bounded else None,
        failure=failure)
    return DetectionOutcome(scores=scores, alarms=alarm_arrays, settings=settings)
