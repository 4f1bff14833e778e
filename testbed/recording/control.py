"""The closed loops of a ``[control]`` run in the Rerun recording: paths, series, views.

Per closed loop ``<run>`` (an ``accommodate`` value: the accommodated loop, then each of
``control.compare``)::

    control/<run>/link_angle/reference   r(t) (C1)
    control/<run>/link_angle/measured    the link angle the sensors delivered (with fs)
    control/<run>/link_angle/true        the plant's link angle
    control/<run>/tracking_error         thl - r
    control/<run>/voltage/applied        u (C5), sent to the motor
    control/<run>/voltage/commanded      u_cmd (C4), before accommodation

The *Control* tab has one view of the tracking error and one of the applied voltage with
every loop in it, then per loop its link angles and its two voltages.
"""

from __future__ import annotations

import numpy as np
import rerun.blueprint as rrb

from testbed.recording.paths import entity_path
from testbed.recording.styles import ESTIMATOR_COLOURS, _lighten
from testbed.run.record import RunRecord

__all__ = [
    "CONTROL_ROOT",
    "control_path",
    "control_series",
    "control_views",
]

CONTROL_ROOT = "control"
"""Root of every closed loop's signals."""

#: Colours of the loops that name no estimator (an estimator keeps its own colour).
_RUN_COLOURS = {"none": (214, 39, 40), "true": (148, 103, 189)}
_REFERENCE = (200, 200, 200, 150)


def control_path(run: str, *parts: str) -> str:
    """``control/<run>/<parts...>`` (each part escaped: a run may be ``file.py:Class``)."""
    return entity_path(CONTROL_ROOT, run, *parts)


def _run_colour(run: str, i: int) -> tuple[int, int, int]:
    """The loop's colour: its estimator's, red for ``none``, purple for ``true``."""
    spare = ((44, 160, 44), (255, 127, 14), (140, 86, 75), (23, 190, 207))
    return _RUN_COLOURS.get(run) or ESTIMATOR_COLOURS.get(run) or spare[i % len(spare)]


def control_series(record: RunRecord) -> list[tuple[str, np.ndarray, str, tuple, float]]:
    """Every closed loop's series as ``(path, values, label, colour, width)`` rows.

    Empty for a run without ``[control]``.
    """
    rows = []
    for i, (run, s) in enumerate(record.control.items()):
        hue = _run_colour(run, i)
        rows += [
            (control_path(run, "link_angle", "reference"), s["reference"],
             "r [rad]", _REFERENCE, 2.5),
            (control_path(run, "link_angle", "measured"), s["link_measured"],
             f"thl measured ({run}) [rad]", _lighten(hue), 1.5),
            (control_path(run, "link_angle", "true"), s["link_true"],
             f"thl true ({run}) [rad]", hue, 1.5),
            (control_path(run, "tracking_error"), s["link_true"] - s["reference"],
             f"thl - r ({run}) [rad]", hue, 1.5),
            (control_path(run, "voltage", "applied"), s["u"], f"u applied ({run}) [V]",
             hue, 1.5),
            (control_path(run, "voltage", "commanded"), s["u_cmd"],
             f"u_cmd commanded ({run}) [V]", _lighten(hue), 1.5),
        ]
    return rows


def control_views(record: RunRecord, view) -> list[rrb.View]:
    """The *Control* tab's views; ``view(name, contents)`` makes one time-series view."""
    runs = list(record.control)
    views = [
        view("Tracking error thl - r, every loop",
             [control_path(r, "tracking_error") for r in runs]),
        view("Voltage sent to the motor u, every loop",
             [control_path(r, "voltage", "applied") for r in runs]),
    ]
    for r in runs:
        views += [view(f"Link angle ({r}): reference, measured, true",
                       [control_path(r, "link_angle") + "/**"]),
                  view(f"Voltage ({r}): applied u vs commanded u_cmd",
                       [control_path(r, "voltage") + "/**"])]
    return views
