"""The benchmark (testbed benchmark): the leaderboard's aggregation by definition, and a
tiny end-to-end run (calibration, test members, leaderboard files, resuming)."""

from __future__ import annotations

import math

import pyarrow.parquet as pq
import pytest

from testbed.benchmark.bench import load_benchmark, run_benchmark
from testbed.benchmark.leaderboard import NULL, aggregate, leaderboard_markdown
from testbed.scenario import load_scenario


def _scores(delays, isolated, false_alarms, settle=0.2, cost=10.0):
    return {"missed": sum(d is None for d in delays), "false_alarms": false_alarms,
            "delay_s": delays, "isolated": isolated, "clear_s": [0.1] * len(delays),
            "slowest_settle_s": settle, "steady": {"fa": 0.01, "fs": 0.001},
            "cross_peak": {"fa": 0.5, "fs": None}, "cost_per_sample_us": cost}


def test_aggregate_by_definition():
    results = {
        0: {"events": [{"name": "fa", "end_s": 1.0}], "fault_free_s": 1800.0,
            "estimators": {"x": _scores([0.05], [True], 1)}},
        1: {"events": [{"name": "fa", "end_s": 1.0}, {"name": "fa", "end_s": 2.0}],
            "fault_free_s": 1800.0,
            "estimators": {"x": _scores([0.10, None], [False, None], 0, settle=math.inf)}},
        2: {"events": [], "fault_free_s": 3600.0, "estimators": {"x": _scores([], [], 2)}},
    }
    classes = {0: "offset_actuator", 1: "intermittent_actuator", 2: "none"}
    rows = {(r["estimator"], r["fault_class"]): r for r in aggregate(classes, results)}
    allx = rows[("x", "all")]
    assert allx["episodes"] == 3 and allx["missed_rate"] == pytest.approx(1 / 3)
    assert allx["delay_median_s"] == pytest.approx(0.075)
    assert allx["isolation_rate"] == pytest.approx(0.5)
    assert allx["false_alarms_per_hour"] == pytest.approx(3 / 2.0)  # 3 alarms in 2 hours
    assert allx["settle_median_s"] == pytest.approx(0.2) and allx["never_settled"] == 1 / 3
    assert allx["clear_median_s"] == pytest.approx(0.1)
    assert rows[("x", "none")]["false_alarms_per_hour"] == pytest.approx(2.0)
    null = rows[(NULL, "all")]
    assert null["missed_rate"] == 1.0 and null["false_alarms"] == 0
    assert null["delay_median_s"] is None and null["cost_us"] is None
    text = leaderboard_markdown(list(rows.values()), {"test_set": "t.toml", "members": 3,
                                                      "calibration": "c.toml"})
    assert "test set" in text and "`null`" in text and "intermittent" in text


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("bench")
    paper = load_scenario("paper").path
    (root / "base.toml").write_text('''name = "tiny"
horizon_s = 6.0
baselines = ["kalman"]
[[faults]]
channel = "actuator"
start_s = 3.0
end_s = 4.0
magnitude = 0.3
[bounds]
settle_time_s = "none"
[detection]
thresholds = "none"
arm_after_s = 1.0
[detection.threshold]
ts = { fa = 1.0, fs = 1.0 }
kalman = { fa = 1.0, fs = 1.0 }
''')
    (root / "test.toml").write_text('''scenario = "base.toml"
[vary]
faults = [[], [{ channel = "actuator", start_s = 3.0, end_s = 4.0, magnitude = 0.3 }],
          [{ channel = "sensor", kind = "stuck", start_s = 3.0, end_s = 4.0 }]]
''')
    (root / "cal.toml").write_text(f'''scenario = "{paper}"
[set]
faults = []
horizon_s = 4.0
baselines = ["kalman"]
"bounds.fault_error" = {{}}
"bounds.state_error" = {{}}
[vary]
"input.phases" = [[0.0, 0.0], [1.0, 2.0]]
[calibrate]
window_s = 1.0
skip_s = 1.0
''')
    bm = load_benchmark(root / "test.toml", root / "cal.toml")
    result = run_benchmark(bm, root / "out", workers=1, progress=False)
    return root, bm, result


def test_tiny_benchmark_end_to_end(tiny):
    root, _bm, _result = tiny
    out = root / "out"
    for name in ("leaderboard.md", "leaderboard.parquet", "thresholds.toml",
                 "plots/delays.png", "plots/rates.png"):
        assert (out / name).is_file(), name
    table = pq.read_table(out / "leaderboard.parquet").to_pylist()
    names = {r["estimator"] for r in table}
    assert names == {"ts", "kalman", NULL}
    assert {r["fault_class"] for r in table} == {"all", "none", "offset_actuator", "stuck"}
    offset = next(r for r in table if r["estimator"] == "ts" and
                  r["fault_class"] == "offset_actuator")
    # detected: the members ran with the calibrated thresholds, not the base's 1 V (which
    # a 0.3 V step never crosses)
    assert offset["episodes"] == 1 and offset["missed_rate"] == 0.0
    assert 0 < offset["delay_median_s"] < 0.2
    text = (out / "leaderboard.md").read_text()
    assert "## All fault classes" in text and "stuck sensor" in text


def test_tiny_benchmark_resumes(tiny):
    root, bm, _ = tiny
    journal = root / "out" / "test" / "rows.jsonl"
    before = journal.read_text()
    run_benchmark(bm, root / "out", workers=1, progress=False)
    assert journal.read_text() == before  # nothing ran again
