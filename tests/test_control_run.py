"""A ``[control]`` run end to end: summary, record, recording, report, user estimators.

One short run (3 s, an actuator fault on [1, 2) s, accommodated with the T-S observer and
compared with no accommodation and the oracle) is shared by the module.
"""

from __future__ import annotations

import fnmatch
import json
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from testbed.cli import main
from testbed.recording.log import write_recording
from testbed.report.control import control_figures
from testbed.report.runs import ReportRun
from testbed.report.sections import fault_units, summary_lines
from testbed.run.pipeline import run_scenario
from testbed.run.record import CONTROL_SIGNALS, RunRecord
from testbed.run.summary import RunSummary
from testbed.scenario import load_scenario

SHORT = {"horizon_s": 3.0, "faults": [{"channel": "actuator", "start_s": 1.0, "end_s": 2.0,
                                       "magnitude": 0.3}]}


@pytest.fixture(scope="module")
def result():
    s = load_scenario("sensor_only", **SHORT, control={"accommodate": "ts", "correct": [],
                                                       "compare": ["none", "true"]})
    return run_scenario(s)


def test_the_summary_has_every_loop_and_round_trips(result):
    c = result.summary.control
    assert c.accommodate == "ts" and c.interleaved and list(c.compare) == ["none", "true"]
    assert not c.compare["none"].interleaved
    (w,) = c.windows
    assert (w.name, w.start_s, w.end_s) == ("fa", 1.0, 2.0)
    assert w.rmse_ratio["none"] == pytest.approx(
        w.tracking_rmse_rad / c.compare["none"].windows[0].tracking_rmse_rad)
    assert w.rmse_ratio["none"] < 1.0  # accommodation helps (the start still rings here)
    d = result.summary.to_dict()
    assert RunSummary.from_dict(json.loads(json.dumps(d)), source="test").to_dict() == d


def test_a_run_without_control_has_no_control_key():
    s = load_scenario("sensor_only", horizon_s=2.0, faults=[])
    out = run_scenario(s)
    assert "control" not in out.summary.to_dict() and out.record.control == {}


def test_the_record_keeps_every_loop_and_reads_it_back(result, tmp_path):
    rec = result.record
    assert list(rec.control) == ["ts", "none", "true"]
    # the record's input is the accommodated loop's: the voltage sent to the motor
    assert np.array_equal(rec.u[:, 0], rec.control["ts"]["u"])
    assert np.array_equal(rec.z_true[:, 1], rec.control["ts"]["link_true"])
    rec.save_npz(tmp_path / "record.npz")
    back = RunRecord.load_npz(tmp_path / "record.npz")
    assert list(back.control) == list(rec.control)
    for name in rec.control:
        for key in CONTROL_SIGNALS:
            assert np.array_equal(back.control[name][key], rec.control[name][key])


def test_the_estimates_of_the_record_are_the_ones_fed_back(result):
    # the T-S observer of the record runs offline over u and y: the in-loop estimates
    rec = result.record
    u_cmd = rec.control["ts"]["u_cmd"]
    assert np.array_equal(rec.u[:, 0], u_cmd - rec.f_est[:, 0])
    # bit for bit because the record was re-run with the numpy loops (step()'s arithmetic)
    assert result.summary.estimators["ts"].loop == "numpy"


def test_a_control_bound_fails_the_run_and_is_named():
    s = load_scenario("sensor_only", **SHORT, control={"accommodate": "none"},
                      bounds={"tracking_max_abs_rad": 1e-4})
    out = run_scenario(s)
    assert not out.summary.passed and not out.summary.control.passed
    assert out.summary.failure.startswith("control: bounds.tracking_max_abs_rad exceeded")


def _logged(path: Path) -> set[str]:
    return {str(c.entity_path).lstrip("/") for c in RrdReader(path).stream().collect().stream()}


def test_the_recording_has_every_loop_and_its_views_match(result, tmp_path):
    from testbed.recording.blueprint import default_blueprint

    rrd = write_recording(result.record, tmp_path / "c.rrd")
    logged = _logged(rrd)
    for run in ("ts", "none", "true"):
        assert f"control/{run}/voltage/applied" in logged
        assert f"control/{run}/link_angle/measured" in logged
    tabs = default_blueprint(result.record, has_3d=False).root_container.contents[0]
    control_tab = [tab for tab in tabs.contents if getattr(tab, "name", None) == "Control"]
    (tab,) = control_tab
    assert len(tab.contents) == 2 + 2 * 3
    for view in tab.contents:
        for expr in view.contents:
            assert any(fnmatch.fnmatch(p, expr.replace("/**", "/*")) for p in logged), expr


def test_the_report_draws_each_window_with_and_without_accommodation(result, tmp_path):
    run = ReportRun(tmp_path, "run", result.summary, result.record)
    assert control_figures(run, tmp_path) == [
        ("run: fa window [1, 2) s, tracking error and voltage with and without "
         "accommodation", "run_control01.png")]
    assert (tmp_path / "run_control01.png").is_file()
    text = "\n".join(summary_lines(result.summary, fault_units(result.record)))
    assert "### Fault-tolerant control" in text and "none: " in text


USER = '''
import numpy as np

class Fixed:
    """Claims fa = 0.3 V from the start (and fs = 0): a user estimator, in the loop."""
    name = "fixed"
    tunables = {}

    def __init__(self, context, fail_at=-1):
        self.n, self.fail_at, self.k = 4 + len(context.fault_names), fail_at, 0

    def reset(self):
        self.k = 0
        return self._x()

    def _x(self):
        x = np.zeros(self.n)
        x[4] = 0.3
        return x

    def step(self, u, y):
        self.k += 1
        if self.k == self.fail_at:
            raise RuntimeError("broken on purpose")
        return self._x()

    def run(self, u, y):
        self.reset()
        return np.array([self._x() for _ in range(len(u))])
'''


def _user_scenario(tmp_path: Path, extra: str = "") -> Path:
    """``accommodate = "fixed.py:Fixed"``; ``extra``: top-level keys and tables before it."""
    (tmp_path / "fixed.py").write_text(USER)
    path = tmp_path / "u.toml"
    path.write_text(f'name = "u"\nhorizon_s = 1.0\n{extra}[control]\n'
                    'accommodate = "fixed.py:Fixed"\ncorrect = []\n')
    return path


def test_a_user_estimator_feeds_back(tmp_path):
    out = run_scenario(load_scenario(_user_scenario(tmp_path)))
    loop = out.record.control["fixed.py:Fixed"]
    assert out.summary.control.interleaved
    assert np.allclose(loop["u"], loop["u_cmd"] - 0.3, rtol=0, atol=1e-15)


def test_a_user_estimator_that_breaks_in_the_loop_is_exit_1_one_line(tmp_path, capsys,
                                                                     monkeypatch):
    # settings reach an in-loop estimator through [estimator_settings], which names the
    # scenario's baselines: it is one of them too
    path = _user_scenario(tmp_path, 'baselines = ["fixed.py:Fixed"]\n'
                                    "[estimator_settings.fixed]\nfail_at = 5\n")
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    assert main(["run", str(path), "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fixed.py:Fixed" in err[0] and "broken on purpose" in err[0]
    assert sorted(p.name for p in tmp_path.iterdir()) == before
