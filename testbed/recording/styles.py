"""How each signal and estimator looks in the Rerun views: one colour per estimator, everywhere.

The T-S observer ``ts`` and the baselines (e.g. ``ekf``, ``kalman``) each have one colour
in every view (:data:`ESTIMATOR_COLOURS`) and their name in every legend
(:data:`ESTIMATOR_LABELS`); true and injected signals are translucent light grey and thicker.
"""

from __future__ import annotations

from testbed.recording.paths import (
    TS_ESTIMATOR,
    estimators,
)
from testbed.run.record import RunRecord

__all__ = [
    "ESTIMATOR_COLOURS",
    "ESTIMATOR_LABELS",
    "estimator_styles",
]


# Tableau-10, as 8-bit RGB: one hue per signal within a view.
_PALETTE: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
)
_TRUE_WIDTH = 2.5
_EST_WIDTH = 1.5

_TRUE_COLOUR = (200, 200, 200, 150)
"""True states and injected faults: light grey (the viewer's background is dark), thick
and translucent: Rerun (0.41, as observed) draws a view's series in entity-path order,
so ``plant/state/...`` lies over every estimate of a state, which must show through it."""

ESTIMATOR_COLOURS: dict[str, tuple[int, int, int]] = {
    TS_ESTIMATOR: _PALETTE[0],
    "ekf": _PALETTE[1],
    "kalman": _PALETTE[2],
}
"""One colour per estimator, in every view: T-S blue, EKF orange, Kalman green."""

ESTIMATOR_LABELS: dict[str, str] = {TS_ESTIMATOR: "T-S", "ekf": "EKF", "kalman": "Kalman"}
"""How the legends name each estimator."""


def _colour(i: int) -> tuple[int, int, int]:
    return _PALETTE[i % len(_PALETTE)]


def _lighten(rgb: tuple[int, int, int], amount: float = 0.5) -> tuple[int, int, int]:
    """Mix a colour with white: the estimate's tint of its true signal's hue."""
    return tuple(int(round(c + (255 - c) * amount)) for c in rgb)  # type: ignore[return-value]


def estimator_styles(record: RunRecord) -> dict[str, tuple[str, tuple[int, int, int]]]:
    """Legend name and colour of every estimator of a record, the same in every view.

    Parameters
    ----------
    record : RunRecord
        The run; the estimators are :func:`testbed.recording.paths.estimators`.

    Returns
    -------
    dict of str to (str, (int, int, int))
        ``name -> (legend name, 8-bit RGB)``, e.g. ``"ts" -> ("T-S", (31, 119, 180))``;
        a baseline without a fixed style gets its own name and the next unused colour.
    """
    used = set(ESTIMATOR_COLOURS.values())
    spare = iter([c for c in _PALETTE if c not in used])
    styles = {}
    for name in estimators(record):
        colour = ESTIMATOR_COLOURS.get(name) or next(spare, _PALETTE[-1])
        styles[name] = (ESTIMATOR_LABELS.get(name, name), colour)
    return styles
