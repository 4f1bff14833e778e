"""Fault diagnosis on every estimator: alarms from fault estimates, and how they score.

:mod:`~testbed.diagnosis.detection` is the decision rule (statistic, threshold,
persistence), :mod:`~testbed.diagnosis.scoring` scores alarms against the injected faults
(detections, delays, isolation, false alarms), :mod:`~testbed.diagnosis.classes` names
the fault classes. The calibrated thresholds shipped with the testbed are in
``testbed/diagnosis/thresholds/`` (written by ``testbed calibrate``,
:mod:`testbed.benchmark.calibrate`). Everything is defined in ``docs/diagnosis.md``.

Layering: the run pipeline imports this package; it imports only the scenario schema and
numpy (``run -> diagnosis -> scenario``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from testbed.diagnosis.detection import alarms
from testbed.diagnosis.scoring import score_alarms
from testbed.scenario.detection import DetectionConfig

__all__ = ["judge_detection", "run_detection"]


def run_detection(cfg: DetectionConfig, thresholds: Mapping[str, Mapping[str, float]],
                  t: np.ndarray, estimates: Mapping[str, np.ndarray], windows,
                  fault_names: Sequence[str]) -> tuple[dict[str, dict], dict[str, np.ndarray]]:
    """Alarms and their scores for every estimator, by one rule.

    Parameters
    ----------
    cfg : DetectionConfig
        The scenario's ``[detection]``.
    thresholds : estimator -> fault -> threshold (:func:`testbed.scenario.detection_thresholds`).
    t : (N,) sample times.
    estimates : estimator -> (N, nf) fault estimates.
    windows : the run's fault windows (:class:`testbed.plant.signals.FaultWindow`).
    fault_names : the columns of the estimates.

    Returns
    -------
    scores : estimator -> ``{"thresholds": {...}, **score_alarms(...)}``
    alarm_arrays : estimator -> (N, nf) bool alarms
    """
    scores, arrays = {}, {}
    for name, f_est in estimates.items():
        a = alarms(t, f_est, fault_names, thresholds[name], statistic_kind=cfg.statistic,
                   persistence=cfg.persistence, arm_after_s=cfg.arm_after_s,
                   cusum_drift=cfg.cusum_drift, cusum_cap=cfg.cusum_cap)
        arrays[name] = a
        scores[name] = {"thresholds": {f: float(thresholds[name][f]) for f in fault_names},
                        **score_alarms(t, a, fault_names, windows,
                                       arm_after_s=cfg.arm_after_s,
                                       clear_allowance_s=cfg.clear_allowance_s)}
    return scores, arrays


def judge_detection(cfg: DetectionConfig, scores: Mapping[str, dict], default_judge: str
                    ) -> tuple[bool, str | None]:
    """The detection bounds (``max_missed``, ``max_false_alarms``, ``max_delay_s``) on the
    judged estimators: ``(passed, the first broken bound in one line or None)``."""
    for name in cfg.judge or [default_judge]:
        s = scores[name]
        if cfg.max_missed is not None and s["missed"] > cfg.max_missed:
            missed = [f"{e['name']} at {e['onset_s']:g} s" for e in s["events"]
                      if not e["detected"]]
            return False, (f"detection ({name}): {s['missed']} fault onset(s) missed "
                           f"({', '.join(missed)}; bound {cfg.max_missed})")
        if cfg.max_false_alarms is not None and s["false_alarms"] > cfg.max_false_alarms:
            return False, (f"detection ({name}): {s['false_alarms']} false alarm(s) "
                           f"(bound {cfg.max_false_alarms})")
        if cfg.max_delay_s is not None:
            for e in s["events"]:
                if e["delay_s"] is None or e["delay_s"] > cfg.max_delay_s + 1e-9:
                    took = "missed" if e["delay_s"] is None else f"{e['delay_s']:.3g} s"
                    return False, (f"detection ({name}): {e['name']} at {e['onset_s']:g} s "
                                   f"detected {took} (bound {cfg.max_delay_s:g} s)")
    return True, None
