"""The alarms of ``[detection]`` in the Rerun fault views: one bar per estimator.

Each estimator's alarm on fault ``f`` is logged at ``alarm/<estimator>/<f>`` as a
horizontal bar, in the estimator's colour, at a fixed height above the fault's scale
while the alarm is on and as a gap while it is off; the fault's view (injected vs
estimates) shows it over the curves, one height per estimator so that the bars do not
overlap. The legend names the estimator and its threshold.
"""

from __future__ import annotations

import numpy as np

from testbed.recording.paths import alarm_path
from testbed.recording.styles import estimator_styles
from testbed.run.record import RunRecord

__all__ = ["alarm_series"]


def _scale(record: RunRecord, j: int) -> float:
    """The height the bars of fault column ``j`` sit above: its largest injected value,
    else its largest threshold, else 1."""
    true = np.abs(np.asarray(record.f_true, dtype=float)[:, j])
    top = float(np.nanmax(true)) if true.size else 0.0
    if top > 0:
        return top
    name = record.fault_names[j]
    taus = [v.get(name, 0.0) for v in record.alarm_thresholds.values()]
    return max(taus, default=0.0) or 1.0


def alarm_series(record: RunRecord) -> list[tuple[str, np.ndarray, str, tuple[int, int, int]]]:
    """``(path, values, label, colour)`` of every estimator's alarm on every fault: the
    value is ``(1.1 + 0.08 i) * scale`` (``i`` the estimator's place) while the alarm is
    on, NaN (a gap) while it is off. Empty without alarms."""
    if not record.alarms:
        return []
    styles = estimator_styles(record)
    out = []
    for j, fault in enumerate(record.fault_names):
        scale = _scale(record, j)
        for i, (name, a) in enumerate(record.alarms.items()):
            label, colour = styles.get(name, (name, (127, 127, 127)))
            level = (1.1 + 0.08 * i) * scale
            values = np.where(np.asarray(a)[:, j], level, np.nan)
            tau = record.alarm_thresholds.get(name, {}).get(fault)
            text = f"{label} alarm" + ("" if tau is None else f" (|{fault}| > {tau:.3g})")
            out.append((alarm_path(name, fault), values, text, colour))
    return out
