"""Write one run to a Rerun ``.rrd`` file, headless (no viewer is spawned).

Everything comes from a :class:`~testbed.run.record.RunRecord`; the layout is
:func:`testbed.recording.blueprint.default_blueprint`, the entity paths are those of
:mod:`testbed.recording.paths`.

Each estimator (the T-S observer ``ts`` and the baselines, e.g. ``ekf``, ``kalman``) has
one colour in every view (:data:`ESTIMATOR_COLOURS`) and its name in every legend
(:data:`ESTIMATOR_LABELS`); true and injected signals are translucent light grey and
thicker. The metadata document holds ``record.meta``, the labels and the fault windows,
and the sections the caller gives (``write_recording(..., sections=...)``: ``testbed
run`` gives the report's sections on the run's summary).

Two timelines: ``sim_time`` (a duration timeline, seconds of simulation) and
``sample`` (the observer sample index ``k``). Series are sent column-wise with
``send_columns``; a non-finite value becomes an empty row, which the Rerun time-series
view draws as a break in the line, not as a point.
"""

from __future__ import annotations

import json
import os
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
from rerun.error_utils import catch_and_log_exceptions

from testbed.recording.alarms import alarm_series
from testbed.recording.blueprint import default_blueprint
from testbed.recording.control import control_series
from testbed.recording.geometry import _log_robot
from testbed.recording.paths import (
    EVENTS_PATH,
    META_PATH,
    SAMPLE_TIMELINE,
    SIM_TIMELINE,
    TS_ESTIMATOR,
    error_path,
    estimate_path,
    input_path,
    output_path,
    residual_path,
    true_path,
    weights_path,
)
from testbed.recording.styles import (
    _EST_WIDTH,
    _TRUE_COLOUR,
    _TRUE_WIDTH,
    _colour,
    _lighten,
    estimator_styles,
)
from testbed.recording.tables import _meta_markdown
from testbed.run.record import RunRecord

__all__ = [
    "write_recording",
]


def _label(name: str, unit: str | None, tag: str = "") -> str:
    """Legend label ``"<name> <tag> [<unit>]"``."""
    text = f"{name} {tag}".strip()
    return f"{text} [{unit}]" if unit else text


def _checked(values: object, record: RunRecord, field: str, names: Sequence[str]
             ) -> np.ndarray:
    """Return ``values`` as a float ``(N, len(names))`` array, or raise naming ``field``."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 1:
        arr = arr[:, None]
    if arr.shape != (record.n_samples, len(names)):
        raise ValueError(
            f"RunRecord.{field} has shape {arr.shape}, expected "
            f"({record.n_samples}, {len(names)}) from t and its {len(names)} names"
        )
    return arr


def _matrix(record: RunRecord, field: str, names: Sequence[str]) -> np.ndarray:
    """Return ``record.<field>`` as a float ``(N, len(names))`` array, or raise."""
    return _checked(getattr(record, field), record, field, names)


@dataclass(frozen=True)
class _Series:
    """One scalar time series to send: its entity path, samples and static style."""

    path: str
    values: np.ndarray
    label: str
    colour: tuple[int, ...]  # 8-bit RGB or RGBA
    width: float


def _send_series(rec: rr.RecordingStream, series: _Series, indexes: list[rr.TimeColumn]) -> None:
    """Log one scalar series: its style once as static, its samples as one column.

    Non-finite samples are sent as empty rows: a gap in the plotted line.
    """
    rec.log(
        series.path,
        rr.SeriesLines(names=[series.label], colors=[series.colour], widths=[series.width]),
        static=True,
        strict=True,
    )
    values = np.asarray(series.values, dtype=float)
    finite = np.isfinite(values)
    columns = rr.Scalars.columns(scalars=values[finite])
    if not finite.all():
        columns = columns.partition(finite.astype(np.int64))
    rec.send_columns(series.path, indexes=indexes, columns=columns, strict=True)


def _true_and_estimate(path_true: str, path_est: str, true: np.ndarray, est: np.ndarray,
                       label_true: str, label_est: str, hue: tuple[int, int, int]
                       ) -> list[_Series]:
    """A true signal (full hue, thick) and its estimate (lighter hue, thin)."""
    return [_Series(path_true, true, label_true, hue, _TRUE_WIDTH),
            _Series(path_est, est, label_est, _lighten(hue), _EST_WIDTH)]


def _estimates(record: RunRecord, m: dict[str, np.ndarray]
               ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every estimator's ``(z_est, f_est)``, the T-S observer's first, shapes checked."""
    out = {TS_ESTIMATOR: (m["z_est"], m["f_est"])}
    for name, (z_est, f_est) in record.baselines.items():
        out[name] = (_checked(z_est, record, f"baselines[{name!r}] z_est", record.state_names),
                     _checked(f_est, record, f"baselines[{name!r}] f_est", record.fault_names))
    return out


def _estimator_specs(record: RunRecord, m: dict[str, np.ndarray]) -> list[_Series]:
    """Per state and per fault: the true (or injected) signal, then every estimator's
    estimate and error (estimate - true), in the estimator's colour."""
    styles = estimator_styles(record)
    estimates = _estimates(record, m)
    specs: list[_Series] = []
    for kind, names, units, true, tag in (
        ("state", record.state_names, record.state_units, m["z_true"], "true"),
        ("fault", record.fault_names, record.fault_units, m["f_true"], "injected"),
    ):
        column = 0 if kind == "state" else 1
        units = tuple(units) + (None,) * len(names)
        for i, name in enumerate(names):
            specs.append(_Series(true_path(kind, name), true[:, i],
                                 _label(name, units[i], tag), _TRUE_COLOUR, _TRUE_WIDTH))
            for est, arrays in estimates.items():
                label, colour = styles[est]
                values = arrays[column][:, i]
                specs += [
                    _Series(estimate_path(est, kind, name), values,
                            _label(name, units[i], f"est {label}"), colour, _EST_WIDTH),
                    _Series(error_path(est, kind, name), values - true[:, i],
                            _label(f"e_{name}", units[i], label), colour, _EST_WIDTH),
                ]
    return specs


def _series_specs(record: RunRecord) -> list[_Series]:
    """Every time series of the record, in the order it is sent.

    States and faults as :func:`_estimator_specs`; per output: measured, estimate,
    residual; per rule: weight from the true state and from the estimate; per input: the
    applied value. Outputs, weights and residuals are the T-S observer's alone.
    """
    m = _signal_matrices(record)
    specs = _estimator_specs(record, m)
    y, y_est = m["y"], m["y_est"]
    for i, name in enumerate(record.output_names):
        # outputs are measured states: they carry the state's unit
        unit = (record.state_units[record.state_names.index(name)]
                if name in record.state_names else None)
        specs += _true_and_estimate(
            output_path("measured", name), output_path("estimate", name),
            y[:, i], y_est[:, i], _label(name, unit, "measured"), _label(name, unit, "est"),
            _colour(i))
        # NaN in y (a dropped sample) propagates to the residual: logged as a gap.
        specs.append(_Series(residual_path(name), y_est[:, i] - y[:, i],
                             f"r_{name} = {name}_est - {name}", _colour(i), _EST_WIDTH))
    for i in range(m["mu_true"].shape[1]):
        rule = f"rule_{i + 1}"
        specs += _true_and_estimate(
            weights_path("true", rule), weights_path("estimate", rule),
            m["mu_true"][:, i], m["mu_est"][:, i], f"mu_{i + 1}(true state)",
            f"mu_{i + 1}(estimate)", _colour(i))
    specs += [_Series(input_path(name), m["u"][:, i], _label(name, "V"), _colour(i),
                      _TRUE_WIDTH) for i, name in enumerate(record.input_names)]
    specs += [_Series(path, values, label, colour, _TRUE_WIDTH)
              for path, values, label, colour in alarm_series(record)]
    return specs + [_Series(*row) for row in control_series(record)]  # [control] loops


def _signal_matrices(record: RunRecord) -> dict[str, np.ndarray]:
    """The record's signals as float ``(N, channels)`` arrays, shapes checked."""
    m = {field: _matrix(record, field, names) for field, names in (
        ("z_true", record.state_names), ("z_est", record.state_names),
        ("f_true", record.fault_names), ("f_est", record.fault_names),
        ("y", record.output_names), ("y_est", record.output_names),
        ("u", record.input_names),
    )}
    mu_true = np.asarray(record.mu_true, dtype=float)
    mu_est = np.asarray(record.mu_est, dtype=float)
    if mu_true.shape != mu_est.shape or mu_true.shape[0] != record.n_samples:
        raise ValueError(
            f"RunRecord.mu_true {mu_true.shape} and mu_est {mu_est.shape} must both be "
            f"({record.n_samples}, q)"
        )
    return {**m, "mu_true": mu_true, "mu_est": mu_est}


def _log_signals(rec: rr.RecordingStream, record: RunRecord, indexes: list[rr.TimeColumn]) -> None:
    """Log every time series of the record (:func:`_series_specs`)."""
    for series in _series_specs(record):
        _send_series(rec, series, indexes)


def _nanoseconds(seconds: np.ndarray) -> np.ndarray:
    """Seconds to ``timedelta64[ns]``, rounded to the nearest nanosecond.

    ``rr.TimeColumn(duration=<float array>)`` truncates ``seconds * 1e9``, so
    ``343 * 0.012`` would land one nanosecond early; rounding here keeps ``sim_time``
    equal to ``record.t`` to the nanosecond.
    """
    return (
        np.round(np.asarray(seconds, dtype=float) * 1e9).astype(np.int64).astype("timedelta64[ns]")
    )


def _log_events(rec: rr.RecordingStream, record: RunRecord) -> None:
    """One text-log row at each fault onset (WARN) and end (INFO), on both timelines."""
    rows: list[tuple[float, str, str]] = []
    for w in record.windows:
        rows.append(
            (
                float(w.onset_s),
                f"{w.name}: {w.kind} fault onset, magnitude {w.magnitude:g}, "
                f"window [{w.onset_s:g}, {w.end_s:g}] s",
                "WARN",
            )
        )
        rows.append((float(w.end_s), f"{w.name}: {w.kind} fault end", "INFO"))
    if not rows:
        return
    rows.sort(key=lambda r: r[0])
    times = np.array([r[0] for r in rows])
    samples = np.searchsorted(np.asarray(record.t, dtype=float), times - 1e-12)
    rec.send_columns(
        EVENTS_PATH,
        indexes=[
            rr.TimeColumn(SIM_TIMELINE, duration=_nanoseconds(times)),
            rr.TimeColumn(SAMPLE_TIMELINE, sequence=samples.astype(np.int64)),
        ],
        columns=rr.TextLog.columns(text=[r[1] for r in rows], level=[r[2] for r in rows]),
        strict=True,
    )


def _log_meta(rec: rr.RecordingStream, record: RunRecord, sections: Sequence[str]) -> None:
    """Metadata as a static markdown document and ``record.meta`` as recording properties."""
    rec.log(
        META_PATH,
        rr.TextDocument(_meta_markdown(record, sections), media_type=rr.MediaType.MARKDOWN),
        static=True,
        strict=True,
    )
    meta = dict(record.meta)
    name_parts = [
        str(meta[k]) for k in ("scenario", "method") if meta.get(k) is not None
    ]
    if name_parts:
        rec.send_recording_name(" / ".join(name_parts))
    props: dict[str, object] = {}
    for key, value in meta.items():
        if value is None:
            continue
        if isinstance(value, (bool, int, float, str)):
            props[str(key)] = value
        else:
            props[str(key)] = json.dumps(value)
    props["n_samples"] = record.n_samples
    props["fault_windows"] = json.dumps([w.__dict__ for w in record.windows])
    rec.send_property("run", rr.AnyValues(**props))


def write_recording(
    record: RunRecord,
    path: str | Path,
    *,
    mjcf_path: str | Path | None = None,
    sections: Sequence[str] = (),
    application_id: str = "ts_observer_testbed",
) -> Path:
    """Write a run to a Rerun ``.rrd`` file with its default blueprint.

    A dedicated :class:`rerun.RecordingStream` (fresh recording id, never made the
    global or thread default) streams to a temporary file that replaces ``path`` only
    once everything was written, so a failure leaves no half-written recording. No
    viewer is spawned; open the result with ``rerun <path>``.

    Parameters
    ----------
    record : RunRecord
        The run to log.
    path : str or Path
        Output ``.rrd`` file; parent directories are created.
    mjcf_path : str or Path, optional
        MJCF model of the plant. When given, its geoms are logged under
        ``robot/<body>/<geom>`` and the body poses at every sample, computed from
        ``record.qpos`` with ``mujoco.mj_kinematics``; the blueprint then shows a 3D view.
    sections : sequence of str, optional
        Markdown lines added to the metadata document: ``testbed run`` gives the report's
        sections on the run's summary (:func:`testbed.report.sections.summary_lines`:
        the estimators compared, the certificate, the plant against the model).
    application_id : str, optional
        Rerun application id, which also keys the viewer's stored blueprint.

    Returns
    -------
    Path
        The written file.

    Raises
    ------
    ValueError
        If the record's arrays disagree with its labels or with the MJCF's ``nq``, or if
        the record is empty.
    """
    path = Path(path)
    if record.n_samples == 0:
        raise ValueError("RunRecord has no samples: nothing to record")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".part")
    t = np.asarray(record.t, dtype=float)
    indexes = [
        rr.TimeColumn(SIM_TIMELINE, duration=_nanoseconds(t)),
        rr.TimeColumn(SAMPLE_TIMELINE, sequence=np.arange(record.n_samples, dtype=np.int64)),
    ]

    rec = rr.RecordingStream(application_id, recording_id=uuid.uuid4())
    try:
        # Strict: a malformed call raises here instead of becoming a warning in the file.
        with catch_and_log_exceptions(strict=True):
            rec.save(tmp)
            rec.send_blueprint(
                default_blueprint(record, has_3d=mjcf_path is not None),
                make_active=True,
                make_default=True,
            )
            _log_meta(rec, record, sections)
            _log_signals(rec, record, indexes)
            _log_events(rec, record)
            if mjcf_path is not None:
                _log_robot(rec, record, Path(mjcf_path), indexes)
            rec.flush()
    except BaseException:
        rec.disconnect()
        tmp.unlink(missing_ok=True)
        raise
    rec.disconnect()
    os.replace(tmp, path)
    return path
