"""The default Rerun layout of one run.

:mod:`testbed.recording.log` logs every signal of a :class:`~testbed.run.record.RunRecord`
under the paths of :mod:`testbed.recording.paths`, and :func:`default_blueprint` lays
them out so that
``rerun runs/<scenario>/<scenario>.rrd`` opens ready to read: time-series views (one per
fault and per state, every estimator in it: the T-S observer and the baselines; then the
rule weights, residuals, input and outputs), the robot in 3D, the run metadata and the
fault events.

Both modules build every path with the functions of :mod:`testbed.recording.paths`, so a
renamed signal cannot leave an empty view behind.
"""

from __future__ import annotations

import rerun.blueprint as rrb

from testbed.recording.control import control_views
from testbed.recording.paths import (
    EVENTS_PATH,
    META_PATH,
    ROBOT_PATH,
    SIM_TIMELINE,
    alarm_path,
    error_path,
    estimate_path,
    estimators,
    input_path,
    output_path,
    residual_path,
    true_path,
    weights_path,
)
from testbed.run.record import RunRecord

__all__ = ["default_blueprint", "state_groups"]

def _state_kind(name: str, unit: str) -> str:
    """Classify one state as an angle, a velocity, an acceleration or something else."""
    u = unit.replace(" ", "").lower()
    if any(tag in u for tag in ("s^2", "s²", "s**2", "/s2")):
        return "accelerations"
    if u.endswith("/s"):
        return "velocities"
    if u in ("rad", "deg", "m"):
        return "angles"
    n = name.lower()
    if "acc" in n:
        return "accelerations"
    if "vel" in n:
        return "velocities"
    if "angle" in n or "pos" in n:
        return "angles"
    return "other states"


def state_groups(record: RunRecord) -> dict[str, list[int]]:
    """Group the descriptor state columns by physical kind.

    The unit decides first (``rad`` → angle, ``…/s`` → velocity, ``…/s^2`` →
    acceleration), the name second (``angle``, ``vel``, ``acc``), so the grouping does
    not depend on a fixed state order.

    Parameters
    ----------
    record : RunRecord
        The run; only ``state_names`` and ``state_units`` are read.

    Returns
    -------
    dict of str to list of int
        Keys among ``"angles"``, ``"velocities"``, ``"accelerations"`` and
        ``"other states"`` (only non-empty groups), values the column indices into
        ``z_true`` / ``z_est``, in record order.
    """
    groups: dict[str, list[int]] = {}
    units = tuple(record.state_units) + ("",) * len(record.state_names)
    for i, name in enumerate(record.state_names):
        groups.setdefault(_state_kind(name, units[i]), []).append(i)
    order = ("angles", "velocities", "accelerations", "other states")
    return {k: groups[k] for k in order if k in groups}


def _series_view(name: str, contents: list[str], end: float | None) -> rrb.TimeSeriesView:
    """One time-series view over explicit entities, its x axis opening on the whole run.

    The x axis opens on ``[0, end]`` s. Rerun ignores ``view_range`` on an axis linked
    to the global one (``LinkToGlobal``: a window of about 60 s centred on the time
    cursor, i.e. the last 30 s of a run plus empty space when the viewer opens), so the
    axes are independent: zooming one view leaves the others as they are.
    """
    view_range = None
    if end is not None:
        view_range = rrb.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seconds=0.0),
            end=rrb.TimeRangeBoundary.absolute(seconds=end),
        )
    return rrb.TimeSeriesView(
        origin="/",
        contents=contents,
        name=name,
        axis_x=rrb.TimeAxis(link="Independent", view_range=view_range),
        plot_legend=rrb.PlotLegend(corner="RightTop", visible=True),
    )


def default_blueprint(record: RunRecord, has_3d: bool) -> rrb.Blueprint:
    """Build the layout stored in the ``.rrd`` of a run.

    Four tabs on the left: *Faults & errors* (per fault: injected vs every estimator's
    estimate, and every estimator's error; then the rule weights from the true state vs
    from the estimate, and the output residuals), *States* (per state: true vs every
    estimator's estimate), *State errors* (per state: every estimator's error) and
    *Input & outputs* (and *Control*, the closed loops of a ``[control]`` run:
    :func:`testbed.recording.control.control_views`). One view per fault and per state,
    so each plot has one unit and
    the estimators (:func:`estimators`) are told apart by colour. On the right: the robot
    in 3D (when ``has_3d``), the metadata document and the fault event log. The time
    panel opens on the ``sim_time`` timeline; every time axis opens on the whole run
    (:func:`_series_view`).

    Parameters
    ----------
    record : RunRecord
        The run whose signals are laid out (names and the baselines' names only).
    has_3d : bool
        Whether ``robot/`` holds geometry (an MJCF was given to the recorder).

    Returns
    -------
    rerun.blueprint.Blueprint
        The blueprint, ready for ``RecordingStream.send_blueprint``.
    """
    end = float(record.t[-1]) if record.n_samples else None
    tabs = rrb.Tabs(
        rrb.Grid(*_fault_tab(record, end), grid_columns=2, name="Faults & errors"),
        rrb.Grid(*_state_tab(record, end), grid_columns=2, name="States"),
        rrb.Grid(*_state_error_tab(record, end), grid_columns=2, name="State errors"),
        rrb.Vertical(*_io_tab(record, end), name="Input & outputs"),
        *([rrb.Grid(*control_views(record, lambda name, paths: _series_view(name, paths, end)),
                    grid_columns=2, name="Control")] if record.control else []),
        active_tab=0,
    )
    row_shares = [2.0, 2.0, 1.0] if has_3d else [3.0, 1.0]
    return rrb.Blueprint(
        rrb.Horizontal(
            tabs,
            rrb.Vertical(*_side_views(has_3d), row_shares=row_shares),
            column_shares=[3.0, 1.0],
        ),
        rrb.TimePanel(timeline=SIM_TIMELINE),
        rrb.SelectionPanel(expanded=False),
        collapse_panels=False,
    )


def _fault_tab(record: RunRecord, end: float | None) -> list[rrb.TimeSeriesView]:
    """Per fault: injected vs estimates; per fault: the errors; rule weights; residuals."""
    names = estimators(record)
    return [
        _series_view(
            f"{f}: injected vs estimate" + (" (bars: alarms)" if record.alarms else ""),
            [true_path("fault", f)] + [estimate_path(e, "fault", f) for e in names]
            + [alarm_path(e, f) for e in record.alarms],
            end,
        )
        for f in record.fault_names
    ] + [
        _series_view(
            f"{f} estimation error (estimate - true)",
            [error_path(e, "fault", f) for e in names],
            end,
        )
        for f in record.fault_names
    ] + [
        _series_view(
            "Rule weights: from true state vs from estimate",
            [weights_path("true") + "/**", weights_path("estimate") + "/**"],
            end,
        ),
        _series_view(
            "Output residuals y_est - y",
            [residual_path(y) for y in record.output_names],
            end,
        ),
    ]


def _states_in_group_order(record: RunRecord) -> list[str]:
    """State names grouped by kind (:func:`state_groups`): angles, velocities, ..."""
    return [record.state_names[i] for idx in state_groups(record).values() for i in idx]


def _state_tab(record: RunRecord, end: float | None) -> list[rrb.TimeSeriesView]:
    """One view per state, true vs every estimator's estimate, grouped by kind."""
    names = estimators(record)
    return [
        _series_view(
            f"{s}: true vs estimate",
            [true_path("state", s)] + [estimate_path(e, "state", s) for e in names],
            end,
        )
        for s in _states_in_group_order(record)
    ]


def _state_error_tab(record: RunRecord, end: float | None) -> list[rrb.TimeSeriesView]:
    """One view per state: every estimator's error, grouped by kind."""
    names = estimators(record)
    return [
        _series_view(
            f"{s} estimation error (estimate - true)",
            [error_path(e, "state", s) for e in names],
            end,
        )
        for s in _states_in_group_order(record)
    ]


def _io_tab(record: RunRecord, end: float | None) -> list[rrb.TimeSeriesView]:
    """The applied input and the measured vs estimated outputs."""
    return [
        _series_view("Input", [input_path(u) for u in record.input_names], end),
        _series_view(
            "Outputs: measured vs estimate",
            [output_path("measured", y) for y in record.output_names]
            + [output_path("estimate", y) for y in record.output_names],
            end,
        ),
    ]


def _side_views(has_3d: bool) -> list[rrb.View]:
    """The robot in 3D (when there is geometry), the metadata and the fault events."""
    side: list[rrb.View] = []
    if has_3d:
        # Look along the hinge axis (world y, from +y: the housing and mount sit at -y and
        # would hide the link) at the joint, 0.6 m above the floor, so the
        # rotor and the swinging link are seen side on.
        side.append(
            rrb.Spatial3DView(
                origin=ROBOT_PATH,
                name="Robot (MuJoCo)",
                eye_controls=rrb.EyeControls3D(
                    position=[0.3, 1.0, 0.7], look_target=[0.0, 0.0, 0.45], eye_up=[0, 0, 1]
                ),
            )
        )
    side.append(rrb.TextDocumentView(origin=META_PATH, name="Run metadata"))
    side.append(rrb.TextLogView(origin=EVENTS_PATH, name="Fault events"))
    return side
