"""The ``control`` section of ``summary.json``: tracking and effort of each closed loop.

Definitions (docs/control.md, "Metrics"): the tracking error is ``e_k = thl_k - r_k``
(the *true* link angle of the plant against the reference); over a set of samples ``S``
``tracking_rmse_rad = sqrt(mean_S e_k^2)`` and ``tracking_max_abs_rad = max_S |e_k|``;
the effort is the voltage sent to the motor, ``u_k`` of (C5), with
``effort_max_abs_v = max_S |u_k|`` and ``effort_max_time_s`` the first ``t_k`` where it
is reached. ``S`` is the whole run, or one fault window ``[start_s, end_s)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from testbed.typed_json import OPTIONAL, JsonSection

__all__ = [
    "ControlBound",
    "ControlRun",
    "ControlSummary",
    "ControlWindow",
]


@dataclass
class ControlWindow(JsonSection):
    """Tracking and effort over one fault window ``[start_s, end_s)`` of fault ``name``.

    ``rmse_ratio[c]`` (the accommodated run only): this window's tracking RMSE divided by
    compared run ``c``'s in the same window (None when that is 0).
    """

    name: str
    kind: str
    start_s: float
    end_s: float
    tracking_rmse_rad: float
    tracking_max_abs_rad: float
    effort_max_abs_v: float
    effort_max_time_s: float
    rmse_ratio: dict[str, float | None] | None = field(default=None, metadata=OPTIONAL)


@dataclass
class ControlRun(JsonSection):
    """One closed loop: tracking and effort over the run and per fault window."""

    accommodate: str
    interleaved: bool
    tracking_rmse_rad: float
    tracking_max_abs_rad: float
    effort_max_abs_v: float
    effort_max_time_s: float
    windows: list[ControlWindow]


@dataclass
class ControlBound(JsonSection):
    """One bound of ``[bounds]`` on the accommodated run (``value <= bound`` passes)."""

    name: str
    value: float | None
    bound: float
    passed: bool = field(metadata={"key": "pass"})


@dataclass
class ControlSummary(ControlRun):
    """The accommodated run's metrics (those of :class:`ControlRun`), the compared runs',
    and the control bounds.

    ``accommodate``: what fed back; ``actuator``: whether ``fa_hat`` was subtracted;
    ``correct``: the channels read as ``y - fs_hat``; ``interleaved``: an estimator
    stepped inside the loop. ``compare`` maps each compared ``accommodate`` value to its
    run; ``passed`` is False when a control bound is exceeded.
    """

    actuator: bool
    correct: list[str]
    compare: dict[str, ControlRun]
    bounds: list[ControlBound]
    passed: bool = field(metadata={"key": "pass"})

    @property
    def failure(self) -> str | None:
        """The first exceeded bound, one line (None when all hold)."""
        for b in self.bounds:
            if not b.passed:
                value = "n/a" if b.value is None else f"{b.value:.4g}"
                return f"control: bounds.{b.name} exceeded: {value} > {b.bound:g}"
        return None
