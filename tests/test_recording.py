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

from testbed.recording import write_recording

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
    assert _static(chunks, "observer/fault/fa", "SeriesLines:names") == ["fa est [V]"]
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
    assert "Faults: injected vs estimate" in names
    assert "Angles: true vs estimate" in names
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
    if binary is None:
        pytest.skip("the `rerun` CLI is not installed next to this Python")
    result = subprocess.run(
        [binary, "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_time_series_view_shows_logged_entities(tmp_path):
    """Each content expression of the default blueprint matches a logged series.

    (A regression: an escaped ``**`` once made the rule-weights view match nothing.)
    """
    import fnmatch

    import rerun.blueprint as rrb

    from testbed.blueprint import default_blueprint

    record = make_record()
    path = write_recording(record, tmp_path / "bp.rrd")
    logged = {str(c.entity_path).lstrip("/") for c in RrdReader(path).stream().collect().stream()}

    def views(node):
        if isinstance(node, rrb.TimeSeriesView):
            yield node
        for child in getattr(node, "contents", None) or []:
            if not isinstance(child, str):
                yield from views(child)

    found = list(views(default_blueprint(record, has_3d=False).root_container))
    assert len(found) >= 8
    for view in found:
        for expr in view.contents:
            pattern = expr.replace("/**", "/*")
            assert any(fnmatch.fnmatch(p, pattern) for p in logged), (view.name, expr)
