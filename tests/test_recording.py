"""The .rrd written by testbed.recording holds the record's numbers, its layout and the 3D poses.

Read back with ``rerun.chunk.RrdReader`` (rerun-sdk 0.41, no extra packages) and compared
with the synthetic record the file was written from.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa
import pytest
import rerun as rr
from conftest_helpers import make_record, write_mjcf
from rerun.chunk import RrdReader

from testbed.recording.log import write_recording

N_SAMPLES = 300


@pytest.fixture(scope="module")
def record():
    return make_record(N_SAMPLES, seed=3)


@pytest.fixture(scope="module")
def mjcf(tmp_path_factory) -> Path:
    return write_mjcf(tmp_path_factory.mktemp("mjcf"))


@pytest.fixture(scope="module")
def rrd(record, mjcf, tmp_path_factory) -> Path:
    return write_recording(record, tmp_path_factory.mktemp("rrd") / "run.rrd", mjcf_path=mjcf)


@pytest.fixture(scope="module")
def chunks(rrd) -> list:
    return list(RrdReader(rrd).stream().collect().stream())


def _temporal(chunks: list, entity: str, component: str) -> dict[str, list]:
    """Rows of one entity's temporal chunks, sorted by sample: sample, sim_time [ns], values."""
    samples, times, values = [], [], []
    for chunk in chunks:
        if chunk.entity_path != "/" + entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        samples += batch.column("sample").to_pylist()
        times += batch.column("sim_time").cast(pa.int64()).to_pylist()
        values += batch.column(component).to_pylist()
    assert samples, f"no temporal {component} logged at {entity}"
    order = np.argsort(samples)
    return {
        "sample": np.asarray(samples)[order],
        "sim_time_ns": np.asarray(times)[order],
        "values": [values[i] for i in order],
    }


def _static(chunks: list, entity: str, component: str) -> list:
    for chunk in chunks:
        if chunk.entity_path == "/" + entity and chunk.is_static:
            batch = chunk.to_record_batch()
            if component in batch.schema.names:
                return batch.column(component).to_pylist()[-1]
    raise AssertionError(f"no static {component} at {entity}")


def _scalars(chunks: list, entity: str) -> np.ndarray:
    """The logged series as floats, NaN where the row is empty (a gap)."""
    rows = _temporal(chunks, entity, "Scalars:scalars")["values"]
    return np.array([r[0] if r else np.nan for r in rows])


@pytest.mark.parametrize(
    ("entity", "expected"),
    [
        ("plant/state/link_angle", lambda r: r.z_true[:, 1]),
        ("observer/state/motor_velocity", lambda r: r.z_est[:, 2]),
        ("fault/injected/fa", lambda r: r.f_true[:, 0]),
        ("observer/fault/fs", lambda r: r.f_est[:, 1]),
        ("error/fault/fa", lambda r: r.f_est[:, 0] - r.f_true[:, 0]),
        ("weights/true/rule_2", lambda r: r.mu_true[:, 1]),
        ("weights/estimate/rule_1", lambda r: r.mu_est[:, 0]),
        ("input/u", lambda r: r.u[:, 0]),
    ],
)
def test_series_equal_record(chunks, record, entity, expected):
    # float64 all the way (Scalars are f64): exact equality is expected.
    np.testing.assert_array_equal(_scalars(chunks, entity), expected(record))


def test_timelines_are_record_time_and_sample_index(chunks, record):
    rows = _temporal(chunks, "plant/state/motor_angle", "Scalars:scalars")
    np.testing.assert_array_equal(rows["sample"], np.arange(N_SAMPLES))
    # sim_time is a duration timeline in ns, rounded (not truncated) from t in seconds.
    np.testing.assert_array_equal(rows["sim_time_ns"], np.round(record.t * 1e9).astype(np.int64))


def test_dropped_samples_are_gaps(chunks, record):
    dropped = np.isnan(record.y[:, 1])
    assert dropped.any(), "the synthetic record should drop some link-angle samples"
    rows = _temporal(chunks, "residual/link_angle", "Scalars:scalars")["values"]
    assert [len(r) == 0 for r in rows] == dropped.tolist()
    residual = _scalars(chunks, "residual/link_angle")
    np.testing.assert_array_equal(residual, record.y_est[:, 1] - record.y[:, 1])
    measured = _scalars(chunks, "plant/output/link_angle")
    np.testing.assert_array_equal(measured, record.y[:, 1])


def test_series_style_is_static_with_units(chunks):
    names = _static(chunks, "plant/state/motor_velocity", "SeriesLines:names")
    assert names == ["motor_velocity true [rad/s]"]
    assert _static(chunks, "observer/fault/fa", "SeriesLines:names") == ["fa est T-S [V]"]
    assert len(_static(chunks, "plant/state/motor_velocity", "SeriesLines:colors")) == 1


def test_fault_events_at_onsets_and_ends(chunks, record):
    rows = _temporal(chunks, "events", "TextLog:text")
    times = np.sort(rows["sim_time_ns"])
    edges = np.sort([w.onset_s for w in record.windows] + [w.end_s for w in record.windows])
    np.testing.assert_array_equal(times, np.round(edges * 1e9).astype(np.int64))
    texts = [v[0] for v in rows["values"]]
    assert sum("onset" in s for s in texts) == len(record.windows)


def test_metadata_document_and_properties(chunks, record):
    doc = _static(chunks, "meta", "TextDocument:text")[0]
    assert record.meta["scenario"] in doc and "beta" in doc and "W_1" in doc
    assert _static(chunks, "meta", "TextDocument:media_type") == ["text/markdown"]
    assert _static(chunks, "__properties/run", "method") == [record.meta["method"]]
    assert _static(chunks, "__properties/run", "beta") == [record.meta["beta"]]


def test_blueprint_is_stored(rrd):
    reader = RrdReader(rrd)
    (blueprint,) = reader.blueprints()
    assert blueprint.application_id == reader.recordings()[0].application_id
    names, classes = [], []
    for chunk in reader.stream(store=blueprint).collect().stream():
        batch = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in batch.schema.names:
            names += [v[0] for v in batch.column("ViewBlueprint:display_name").to_pylist()]
            classes += [v[0] for v in batch.column("ViewBlueprint:class_identifier").to_pylist()]
    assert "fa: injected vs estimate" in names
    assert "link_angle: true vs estimate" in names
    assert "Rule weights: from true state vs from estimate" in names
    assert {"TimeSeries", "3D", "TextDocument", "TextLog"} <= set(classes)


def test_robot_geometry_and_poses(chunks, record, mjcf):
    assert _static(chunks, "robot/motor/rotor", "Cylinders3D:radii") == [pytest.approx(0.03)]
    assert _static(chunks, "robot/link/arm", "Capsules3D:lengths") == [pytest.approx(0.155)]

    model = mujoco.MjModel.from_xml_path(str(mjcf))
    data = mujoco.MjData(model)
    link = model.body("link").id
    translations = _temporal(chunks, "robot/link", "Transform3D:translation")["values"]
    quaternions = _temporal(chunks, "robot/link", "Transform3D:quaternion")["values"]
    assert len(translations) == len(quaternions) == N_SAMPLES
    for k in (0, N_SAMPLES // 3, N_SAMPLES - 1):
        data.qpos[:] = record.qpos[k]
        mujoco.mj_kinematics(model, data)
        # Rerun stores transforms as float32: compare to float32 resolution.
        np.testing.assert_allclose(translations[k][0], data.xpos[link], atol=1e-6)
        xyzw = np.asarray(quaternions[k][0])
        wxyz = data.xquat[link]
        np.testing.assert_allclose(abs(xyzw @ wxyz[[1, 2, 3, 0]]), 1.0, atol=1e-6)


def test_no_robot_without_mjcf(record, tmp_path):
    path = write_recording(record, tmp_path / "plain.rrd")
    entities = {c.entity_path for c in RrdReader(path).stream().collect().stream()}
    assert not any(e.startswith("/robot") for e in entities)
    assert "/plant/state/motor_angle" in entities


def test_independent_recordings_and_no_global_leak(record, tmp_path):
    before = rr.get_global_data_recording()
    a = write_recording(record, tmp_path / "a.rrd")
    b = write_recording(record, tmp_path / "b.rrd")
    assert rr.get_global_data_recording() is before
    ids = {RrdReader(p).recordings()[0].recording_id for p in (a, b)}
    assert len(ids) == 2


def test_bad_qpos_raises_and_writes_nothing(record, mjcf, tmp_path):
    bad = make_record(50)
    bad.qpos = bad.qpos[:, :1]
    with pytest.raises(ValueError, match="nq"):
        write_recording(bad, tmp_path / "bad.rrd", mjcf_path=mjcf)
    assert list(tmp_path.iterdir()) == []


def _rerun_binary() -> str | None:
    local = Path(sys.executable).parent / "rerun"
    return str(local) if local.exists() else shutil.which("rerun")


def test_rrd_verify_cli(rrd):
    binary = _rerun_binary()
    assert binary is not None, "rerun-sdk installs the `rerun` CLI; it is missing here"
    result = subprocess.run(
        [binary, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stdout + result.stderr


def _time_series_views(node):
    import rerun.blueprint as rrb

    if isinstance(node, rrb.TimeSeriesView):
        yield node
    for child in getattr(node, "contents", None) or []:
        if not isinstance(child, str):
            yield from _time_series_views(child)


def _logged(path: Path) -> set[str]:
    return {str(c.entity_path).lstrip("/") for c in RrdReader(path).stream().collect().stream()}


@pytest.mark.parametrize("with_baselines", [False, True])
def test_every_time_series_view_shows_logged_entities(tmp_path, with_baselines):
    """Each content expression of the default blueprint matches a logged series.

    (A regression: an escaped ``**`` once made the rule-weights view match nothing.)
    """
    import fnmatch

    from testbed.recording.blueprint import default_blueprint

    record = _with_baselines(make_record()) if with_baselines else make_record()
    logged = _logged(write_recording(record, tmp_path / "bp.rrd"))
    found = list(_time_series_views(default_blueprint(record, has_3d=False).root_container))
    # one view per fault estimate and error, per state estimate and error, 2 T-S only
    # (weights, residuals), 2 input/output
    n_faults, n_states = len(record.fault_names), len(record.state_names)
    assert len(found) == 2 * n_faults + 2 * n_states + 4
    for view in found:
        for expr in view.contents:
            pattern = expr.replace("/**", "/*")
            assert any(fnmatch.fnmatch(p, pattern) for p in logged), (view.name, expr)


# --- baselines: every estimator under its own path, in the T-S observer's views -----------

BASELINES = ("ekf", "kalman")


def _with_baselines(record):
    """The record with two synthetic baselines whose values are easy to tell apart:
    ``ekf`` = T-S estimate + 0.01 (states) and 0.9 x T-S (faults); ``kalman`` = true +
    0.02 with a NaN block in its fs estimate (a gap)."""
    import dataclasses

    kalman_f = record.f_true + 0.02
    kalman_f[10:15, 1] = np.nan
    return dataclasses.replace(record, baselines={
        "ekf": (record.z_est + 0.01, 0.9 * record.f_est),
        "kalman": (record.z_true + 0.02, kalman_f),
    })


@pytest.fixture(scope="module")
def record_b(record):
    return _with_baselines(record)


@pytest.fixture(scope="module")
def chunks_b(record_b, tmp_path_factory) -> list:
    path = write_recording(record_b, tmp_path_factory.mktemp("rrd_b") / "run.rrd")
    return list(RrdReader(path).stream().collect().stream())


@pytest.mark.parametrize(
    ("entity", "expected"),
    [
        ("estimate/ekf/fault/fa", lambda r: 0.9 * r.f_est[:, 0]),
        ("estimate/ekf/state/link_angle", lambda r: r.z_est[:, 1] + 0.01),
        ("error/ekf/fault/fs", lambda r: 0.9 * r.f_est[:, 1] - r.f_true[:, 1]),
        ("error/ekf/state/motor_velocity", lambda r: r.z_est[:, 2] + 0.01 - r.z_true[:, 2]),
        ("estimate/kalman/state/motor_angle", lambda r: r.z_true[:, 0] + 0.02),
        ("estimate/kalman/fault/fa", lambda r: r.f_true[:, 0] + 0.02),
        # the T-S observer's paths and values are unchanged by the baselines
        ("observer/fault/fs", lambda r: r.f_est[:, 1]),
        ("error/fault/fa", lambda r: r.f_est[:, 0] - r.f_true[:, 0]),
    ],
)
def test_baseline_series_equal_record(chunks_b, record, entity, expected):
    # the same float64 arithmetic on both sides: exact equality is expected.
    np.testing.assert_array_equal(_scalars(chunks_b, entity), expected(record))


def test_baseline_errors_are_estimate_minus_true_with_gaps(chunks_b, record):
    # kalman = true + 0.02 everywhere it is finite: its error is 0.02 up to rounding of
    # (x + 0.02) - x in float64 (|x| < 1: a few ulps of 1, far below 1e-12).
    error = _scalars(chunks_b, "error/kalman/fault/fs")
    gap = np.zeros(N_SAMPLES, dtype=bool)
    gap[10:15] = True
    assert np.isnan(error[gap]).all() and np.isfinite(error[~gap]).all()
    np.testing.assert_allclose(error[~gap], 0.02, rtol=0, atol=1e-12)
    rows = _temporal(chunks_b, "estimate/kalman/fault/fs", "Scalars:scalars")["values"]
    assert [len(r) == 0 for r in rows] == gap.tolist()


def _rgba(rgb) -> int:
    r, g, b = rgb
    return (r << 24) | (g << 16) | (b << 8) | 0xFF


def test_one_colour_and_legend_name_per_estimator(chunks_b, record):
    from testbed.recording.paths import error_path, estimate_path
    from testbed.recording.styles import ESTIMATOR_COLOURS

    legend = {"ts": "T-S", "ekf": "EKF", "kalman": "Kalman"}
    colours = {}
    for est in ("ts", *BASELINES):
        paths = [f(est, "fault", n) for n in record.fault_names
                 for f in (estimate_path, error_path)]
        paths += [f(est, "state", n) for n in record.state_names
                  for f in (estimate_path, error_path)]
        seen = {_static(chunks_b, p, "SeriesLines:colors")[0] for p in paths}
        assert seen == {_rgba(ESTIMATOR_COLOURS[est])}, est
        colours[est] = seen.pop()
        for p in paths:
            (name,) = _static(chunks_b, p, "SeriesLines:names")
            assert legend[est] in name.split(), (p, name)
    assert len(set(colours.values())) == 3
    assert _static(chunks_b, "estimate/ekf/fault/fa", "SeriesLines:names") == ["fa est EKF [V]"]
    assert _static(chunks_b, "error/kalman/state/link_angle", "SeriesLines:names") == [
        "e_link_angle Kalman [rad]"]
    # the true signal is neither estimator's colour
    injected = _static(chunks_b, "fault/injected/fa", "SeriesLines:colors")[0]
    assert injected not in colours.values()


def test_fault_and_error_views_show_every_estimator(record_b):
    from testbed.recording.blueprint import default_blueprint

    views = {v.name: list(v.contents)
             for v in _time_series_views(default_blueprint(record_b, has_3d=False).root_container)}
    for f in record_b.fault_names:
        assert views[f"{f}: injected vs estimate"] == [
            f"fault/injected/{f}", f"observer/fault/{f}", f"estimate/ekf/fault/{f}",
            f"estimate/kalman/fault/{f}"]
        assert views[f"{f} estimation error (estimate - true)"] == [
            f"error/fault/{f}", f"error/ekf/fault/{f}", f"error/kalman/fault/{f}"]
    for s in record_b.state_names:
        assert views[f"{s}: true vs estimate"] == [
            f"plant/state/{s}", f"observer/state/{s}", f"estimate/ekf/state/{s}",
            f"estimate/kalman/state/{s}"]
        assert views[f"{s} estimation error (estimate - true)"] == [
            f"error/state/{s}", f"error/ekf/state/{s}", f"error/kalman/state/{s}"]


def _todays_entities(record) -> set[str]:
    """The entities a record without baselines had before baselines existed (the module
    docstring's layout, written out by hand)."""
    out = {"meta", "events", "__properties", "__properties/run"}
    for s in record.state_names:
        out |= {f"plant/state/{s}", f"observer/state/{s}", f"error/state/{s}"}
    for f in record.fault_names:
        out |= {f"fault/injected/{f}", f"observer/fault/{f}", f"error/fault/{f}"}
    for y in record.output_names:
        out |= {f"plant/output/{y}", f"observer/output/{y}", f"residual/{y}"}
    for i in range(record.mu_true.shape[1]):
        out |= {f"weights/true/rule_{i + 1}", f"weights/estimate/rule_{i + 1}"}
    return out | {f"input/{u}" for u in record.input_names}


def test_no_baselines_gives_todays_entities(record, tmp_path):
    assert record.baselines == {}
    logged = _logged(write_recording(record, tmp_path / "plain.rrd"))
    assert logged == _todays_entities(record)


def test_baselines_add_only_their_own_entities(record, record_b, tmp_path):
    logged = _logged(write_recording(record_b, tmp_path / "b.rrd"))
    added = logged - _todays_entities(record)
    assert _todays_entities(record) <= logged
    expected = {f"{root}/{b}/{kind}/{name}" for root in ("estimate", "error") for b in BASELINES
                for kind, names in (("state", record.state_names), ("fault", record.fault_names))
                for name in names}
    assert added == expected


def test_meta_lists_the_estimators(chunks_b):
    doc = _static(chunks_b, "meta", "TextDocument:text")[0]
    assert "| estimators | T-S, EKF, Kalman |" in doc


@pytest.mark.parametrize(
    ("baselines", "match"),
    [
        ({"ts": None}, "'ts' is reserved"),
        ({"ekf": "wrong shape"}, r"baselines\['ekf'\] z_est has shape"),
    ],
)
def test_bad_baselines_raise_and_write_nothing(record, tmp_path, baselines, match):
    import dataclasses

    if "ekf" in baselines:
        baselines = {"ekf": (record.z_est[:, :2], record.f_est)}
    else:
        baselines = {"ts": (record.z_est, record.f_est)}
    with pytest.raises(ValueError, match=match):
        write_recording(dataclasses.replace(record, baselines=baselines), tmp_path / "bad.rrd")
    assert list(tmp_path.iterdir()) == []


# --- the run's summary in the metadata document: the report's own sections -------------


def test_meta_holds_the_reports_sections_verbatim(record, tmp_path):
    """``testbed run`` gives the report's sections on the summary; they are not re-written."""
    from summary_factory import make_run_summary

    from testbed.report.sections import fault_units, summary_lines

    sections = summary_lines(make_run_summary(record), fault_units(record))
    assert "### Estimators compared" in sections and sections[-1] == ""
    path = write_recording(record, tmp_path / "sections.rrd", sections=sections)
    doc = _static(list(RrdReader(path).stream().collect().stream()), "meta",
                  "TextDocument:text")[0]
    assert "\n".join(sections) in doc
    assert "### Plant and the observer's model" in doc


def test_meta_without_sections_has_no_summary_tables(chunks):
    doc = _static(chunks, "meta", "TextDocument:text")[0]
    assert "Plant and the observer's model" not in doc and "Estimators compared" not in doc


def test_every_time_axis_opens_on_the_whole_run(rrd, record):
    """Each time-series view stores an independent x axis over ``[0, t[-1]]`` (Rerun
    ignores the range of an axis linked to the global one)."""
    reader = RrdReader(rrd)
    (blueprint,) = reader.blueprints()
    links, ranges = [], []
    for chunk in reader.stream(store=blueprint).collect().stream():
        batch = chunk.to_record_batch()
        if "TimeAxis:link" in batch.schema.names:
            links += [v[0] for v in batch.column("TimeAxis:link").to_pylist()]
            ranges += [v[0] for v in batch.column("TimeAxis:view_range").to_pylist()]
    n_views = 2 * len(record.fault_names) + 2 * len(record.state_names) + 4
    assert len(links) == len(ranges) == n_views
    independent = 1  # rerun.blueprint.components.LinkAxis.Independent
    assert set(links) == {independent}
    assert all(r == {"start": 0, "end": round(record.t[-1] * 1e9)} for r in ranges)


def test_meta_json_blocks_read_back_with_one_gain_row_a_line(record, tmp_path):
    import dataclasses
    import json
    import re

    # two rules of a 3 x 2 gain: long enough (> 80 characters of JSON) for its own block
    gains = [[[0.125, -2.5], [3.0, 4.0], [1e-07, 6.0]], [[7.0, 8.0], [9.0, 10.0], [11.0, 12.0]]]
    path = write_recording(dataclasses.replace(record, meta={**record.meta, "gains": gains}),
                           tmp_path / "gains.rrd")
    doc = _static(list(RrdReader(path).stream().collect().stream()), "meta",
                  "TextDocument:text")[0]
    (block,) = re.findall(r"## gains\n\n```json\n(.*?)\n```", doc, flags=re.S)
    assert json.loads(block) == gains
    assert "  [0.125, -2.5]," in block.splitlines()


def test_a_user_estimator_is_drawn_with_its_own_colour(record, tmp_path):
    """A baseline without a fixed style (a user's ``luenberger``) gets every path of a
    shipped one, under its own name and a colour no other estimator of the run has."""
    import dataclasses

    from testbed.recording.paths import error_path, estimate_path
    from testbed.recording.styles import ESTIMATOR_COLOURS

    rec = dataclasses.replace(record, baselines={
        "ekf": (record.z_est + 0.01, 0.9 * record.f_est),
        "luenberger": (record.z_true + 0.03, record.f_true + 0.03)})
    chunks = list(RrdReader(write_recording(rec, tmp_path / "user.rrd")).stream().collect()
                  .stream())
    np.testing.assert_array_equal(_scalars(chunks, "estimate/luenberger/fault/fa"),
                                  record.f_true[:, 0] + 0.03)
    paths = [f("luenberger", kind, n) for kind, names in (("fault", record.fault_names),
                                                          ("state", record.state_names))
             for n in names for f in (estimate_path, error_path)]
    seen = {_static(chunks, p, "SeriesLines:colors")[0] for p in paths}
    assert len(seen) == 1
    others = {_rgba(ESTIMATOR_COLOURS[e]) for e in ("ts", "ekf")}
    assert seen.isdisjoint(others)
    (name,) = _static(chunks, "estimate/luenberger/fault/fa", "SeriesLines:names")
    assert "luenberger" in name.split()
