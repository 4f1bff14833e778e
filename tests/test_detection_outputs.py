"""Where detection shows: record.npz (alarms round trip), the Rerun fault views (alarm
bars), summary.json (typed), and the report (a detection table and figure).

Synthetic records (conftest_helpers.make_record) with alarms set by hand, except the last
test, one short run of a scenario with [detection].
"""

from __future__ import annotations

import dataclasses
import fnmatch

import numpy as np
import pytest
from conftest_helpers import make_record
from rerun.chunk import RrdReader

from testbed.recording.blueprint import default_blueprint
from testbed.recording.log import write_recording
from testbed.run.record import RunRecord


def _with_alarms(record):
    a = np.zeros(record.f_est.shape, dtype=bool)
    a[100:150, 0] = True
    b = np.zeros(record.f_est.shape, dtype=bool)
    b[120:130, 1] = True
    return dataclasses.replace(record, alarms={"ts": a, "ekf": b},
                               baselines={"ekf": (record.z_est, record.f_est)},
                               alarm_thresholds={"ts": {"fa": 0.1, "fs": 0.01},
                                                 "ekf": {"fa": 0.2, "fs": 0.02}})


def test_alarms_round_trip_through_record_npz(tmp_path):
    record = _with_alarms(make_record(300, seed=1))
    record.save_npz(tmp_path / "r.npz")
    back = RunRecord.load_npz(tmp_path / "r.npz")
    assert list(back.alarms) == ["ts", "ekf"]
    for name, a in record.alarms.items():
        np.testing.assert_array_equal(back.alarms[name], a)
        assert back.alarms[name].dtype == bool
    assert back.alarm_thresholds == record.alarm_thresholds


def test_a_record_without_alarms_is_written_as_before(tmp_path):
    record = make_record(50, seed=2)
    record.save_npz(tmp_path / "r.npz")
    with np.load(tmp_path / "r.npz") as data:
        assert not any(k.endswith("_alarms") for k in data.files)
        assert "alarm" not in str(data["labels"])


def _scalars(path, entity: str) -> np.ndarray:
    values, samples = [], []
    for chunk in RrdReader(path).stream().collect().stream():
        if chunk.entity_path != "/" + entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if "Scalars:scalars" in batch.schema.names:
            samples += batch.column("sample").to_pylist()
            values += batch.column("Scalars:scalars").to_pylist()
    order = np.argsort(samples)
    return np.array([values[i][0] if values[i] else np.nan for i in order])


def test_alarm_bars_in_the_fault_views(tmp_path):
    record = _with_alarms(make_record(300, seed=3))
    path = write_recording(record, tmp_path / "a.rrd")
    bar = _scalars(path, "alarm/ts/fa")
    on = record.alarms["ts"][:, 0]
    assert np.all(np.isnan(bar[~on])) and np.all(np.isfinite(bar[on]))
    level = bar[on][0]
    assert np.all(bar[on] == level) and level > np.max(np.abs(record.f_true[:, 0]))
    ekf = _scalars(path, "alarm/ekf/fa")
    assert np.all(np.isnan(ekf))  # ekf never alarmed on fa: an empty bar
    views = default_blueprint(record, has_3d=False).root_container
    fault_view = next(v for v in _views(views) if v.name.startswith("fa: injected"))
    assert {"alarm/ts/fa", "alarm/ekf/fa"} <= set(fault_view.contents)
    logged = {str(c.entity_path).lstrip("/") for c in RrdReader(path).stream().collect().stream()}
    for expr in fault_view.contents:
        assert any(fnmatch.fnmatch(p, expr) for p in logged), expr


def _views(node):
    import rerun.blueprint as rrb

    if isinstance(node, rrb.TimeSeriesView):
        yield node
    for child in getattr(node, "contents", None) or []:
        if not isinstance(child, str):
            yield from _views(child)


@pytest.fixture(scope="module")
def detected_run(tmp_path_factory):
    """A short run with [detection]: one actuator step, given thresholds."""
    from testbed.cli import main

    root = tmp_path_factory.mktemp("det")
    (root / "s.toml").write_text(
        'name = "det"\nhorizon_s = 6.0\nbaselines = ["kalman"]\n'
        '[[faults]]\nchannel = "actuator"\nstart_s = 3.0\nend_s = 4.5\nmagnitude = 0.3\n'
        '[detection]\nthresholds = "none"\narm_after_s = 1.0\nmax_missed = 0\n'
        'judge = ["ts", "kalman"]\n[detection.threshold]\n'
        'ts = { fa = 0.05, fs = 0.5 }\nkalman = { fa = 0.05, fs = 0.5 }\n')
    rc = main(["run", str(root / "s.toml"), "--quiet", "--out", str(root / "run")])
    return root, rc


def test_a_run_with_detection_scores_every_estimator(detected_run):
    from testbed.run.summary import load_summary

    root, rc = detected_run
    s = load_summary(root / "run" / "summary.json")
    assert s.detection is not None and s.detection.passed is True and rc in (0, 1)
    for name in ("ts", "kalman"):
        d = s.estimators[name].detection
        (ev,) = d.events
        assert ev.detected and 0 < ev.delay_s < 0.2 and ev.name == "fa"
        assert d.thresholds == {"fa": 0.05, "fs": 0.5}
        t = np.arange(500) * 0.012  # fault-free: after arming, outside [3, 4.5 + 1)
        free = (t >= 1.0 - 1e-12) & ~((t >= 3.0 - 1e-12) & (t < 5.5 - 1e-12))
        assert d.fault_free_s == pytest.approx(0.012 * free.sum())
    record = RunRecord.load_npz(root / "run" / "record.npz")
    assert set(record.alarms) == {"ts", "kalman"}
    k = int(np.searchsorted(record.t, 3.0 + s.estimators["ts"].detection.events[0].delay_s
                            - 1e-9))
    assert record.alarms["ts"][k, 0] and not record.alarms["ts"][k - 1, 0]


def test_the_report_has_a_detection_table_and_figure(detected_run, tmp_path):
    from testbed.report import write_report

    root, _ = detected_run
    report = write_report([root / "run"], tmp_path / "rep")
    text = report.read_text()
    assert "### Detection" in text and "false alarms / h" in text
    assert "run_detection.png" in text and (tmp_path / "rep" / "run_detection.png").is_file()
