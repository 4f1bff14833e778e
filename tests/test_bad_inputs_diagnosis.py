"""Bad input of the diagnosis layer (issue 18): [detection], thresholds files, fault classes,
calibration files and the benchmark's flags, through the command line.

The same contract as tests/test_bad_inputs.py, whose helpers these cases use: exit code 2,
exactly one line on stderr naming the file and the field (or the flag), no traceback, and
nothing in the working directory written, removed or changed.
"""

from __future__ import annotations

import pytest
from test_bad_inputs import BASE, assert_one_line_exit_2, scenario

#: A [detection] whose thresholds the scenario gives (the 4 s base cannot be armed at the
#: default thresholds' 5 s).
GIVEN = ("[detection]\nthresholds = 'none'\narm_after_s = 0.5\n"
         "[detection.threshold]\nts = { fa = 0.05, fs = 0.005 }\n")

#: A valid thresholds file (as testbed calibrate writes them).
THRESHOLDS = """[rule]
statistic = "band"
persistence = 3
cusum_drift = {}
[conditions]
sample_time_s = 0.012
[thresholds.ts]
fa = 0.05
fs = 0.005
"""

#: A calibration file over the base scenario, fault-free and long enough for one window.
CAL = """scenario = "short.toml"
[set]
faults = []
horizon_s = 20.0
[calibrate]
"""


def _fault(body: str) -> str:
    """The base scenario with its one fault replaced by ``body`` (a [[faults]] table)."""
    start = BASE.index("[[faults]]")
    return BASE[:start] + "[[faults]]\n" + body


CASES = [
    # -------------------------------------------------------------------- [detection]
    ("detection-unknown-field", {"s.toml": scenario(GIVEN + "[detection.x]\n")},
     ["run", "s.toml"], ["s.toml", "detection"]),
    ("detection-misspelt-field", {"s.toml": scenario(GIVEN.replace("arm_after_s", "arm_after"))},
     ["run", "s.toml"], ["s.toml", "detection.arm_after"]),
    ("detection-threshold-negative", {"s.toml": scenario(GIVEN.replace("fa = 0.05", "fa = -0.05"))},
     ["run", "s.toml"], ["s.toml", "detection.threshold.ts.fa"]),
    ("detection-threshold-nan", {"s.toml": scenario(GIVEN.replace("fa = 0.05", "fa = nan"))},
     ["run", "s.toml"], ["s.toml", "detection.threshold.ts.fa"]),
    ("detection-threshold-unknown-fault", {"s.toml": scenario(GIVEN.replace("fa = 0.05",
                                                                            "fx = 0.05"))},
     ["run", "s.toml"], ["s.toml", "detection.threshold.ts.fx"]),
    ("detection-threshold-unknown-estimator", {"s.toml": scenario(GIVEN + "ukf = { fa = 1.0 }\n")},
     ["run", "s.toml"], ["s.toml", "detection.threshold.ukf"]),
    ("detection-no-threshold", {"s.toml": scenario(GIVEN.replace(", fs = 0.005", ""))},
     ["run", "s.toml"], ["s.toml", "detection.thresholds", "'fs'"]),
    ("detection-persistence-zero", {"s.toml": scenario(GIVEN + "").replace(
        "arm_after_s = 0.5", "arm_after_s = 0.5\npersistence = 0")},
     ["run", "s.toml"], ["s.toml", "detection.persistence"]),
    ("detection-cusum-without-drift", {"s.toml": scenario(GIVEN.replace(
        "arm_after_s = 0.5", "arm_after_s = 0.5\nstatistic = 'cusum'"))},
     ["run", "s.toml"], ["s.toml", "detection", "cusum_drift"]),
    ("detection-judge-unknown", {"s.toml": scenario(GIVEN.replace(
        "arm_after_s = 0.5", "arm_after_s = 0.5\njudge = ['ekf']"))},
     ["run", "s.toml"], ["s.toml", "detection.judge"]),
    ("detection-fault-before-arming", {"s.toml": scenario(GIVEN.replace("0.5", "1.5"))},
     ["run", "s.toml"], ["s.toml", "detection.arm_after_s", "faults[0]"]),
    ("detection-default-file-arming", {"s.toml": scenario("[detection]\narm_after_s = 0.5\n")},
     ["run", "s.toml"], ["s.toml", "detection.arm_after_s", "default.toml"]),
    ("detection-other-rule-than-file", {"s.toml": scenario(
        "[detection]\narm_after_s = 0.5\npersistence = 7\n",
        base=BASE.replace("start_s = 1.0", "start_s = 3.5").replace("end_s = 3.0",
                                                                     "end_s = 3.9"))},
     ["run", "s.toml"], ["s.toml", "detection.thresholds", "persistence"]),
    ("detection-file-missing", {"s.toml": scenario(GIVEN.replace("'none'", "'no.toml'"))},
     ["run", "s.toml"], ["s.toml", "detection.thresholds", "no.toml"]),
    ("thresholds-file-negative", {"t.toml": THRESHOLDS.replace("fa = 0.05", "fa = -1.0"),
                                  "s.toml": scenario(GIVEN.replace("'none'", "'t.toml'"))},
     ["run", "s.toml"], ["t.toml", "thresholds.ts.fa"]),
    ("thresholds-file-nan", {"t.toml": THRESHOLDS.replace("fs = 0.005", "fs = nan"),
                             "s.toml": scenario(GIVEN.replace("'none'", "'t.toml'"))},
     ["run", "s.toml"], ["t.toml", "thresholds.ts.fs"]),
    ("thresholds-file-unknown-field", {"t.toml": THRESHOLDS + "[extra]\n",
                                       "s.toml": scenario(GIVEN.replace("'none'", "'t.toml'"))},
     ["run", "s.toml"], ["t.toml", "extra"]),
    ("thresholds-file-sample-time", {"t.toml": THRESHOLDS.replace("0.012", "0.01"),
                                     "s.toml": scenario(GIVEN.replace("'none'", "'t.toml'"))},
     ["run", "s.toml"], ["s.toml", "detection.thresholds", "sample time"]),
    # ------------------------------------------------------------------- fault classes
    ("gain-above-one", {"s.toml": _fault("channel = 'actuator'\nkind = 'gain'\nstart_s = 1.0\n"
                                         "end_s = 3.0\nmagnitude = 1.5\n")},
     ["run", "s.toml"], ["s.toml", "faults.0", "magnitude"]),
    ("gain-zero", {"s.toml": _fault("channel = 'actuator'\nkind = 'gain'\nstart_s = 1.0\n"
                                    "end_s = 3.0\n")},
     ["run", "s.toml"], ["s.toml", "faults.0", "magnitude"]),
    ("sensor-gain-below-minus-one", {"s.toml": _fault(
        "channel = 'sensor'\nkind = 'gain'\nstart_s = 1.0\nend_s = 3.0\nmagnitude = -1.5\n")},
     ["run", "s.toml"], ["s.toml", "faults.0", "magnitude"]),
    ("duty-one", {"s.toml": _fault("channel = 'actuator'\nkind = 'intermittent'\nstart_s = 1.0\n"
                                   "end_s = 3.0\nmagnitude = 0.3\nperiod_s = 1.0\nduty = 1.0\n")},
     ["run", "s.toml"], ["s.toml", "faults.0.duty"]),
    ("duty-negative", {"s.toml": _fault("channel = 'actuator'\nkind = 'intermittent'\n"
                                        "start_s = 1.0\nend_s = 3.0\nmagnitude = 0.3\n"
                                        "period_s = 1.0\nduty = -0.2\n")},
     ["run", "s.toml"], ["s.toml", "faults.0.duty"]),
    ("intermittent-without-period", {"s.toml": _fault(
        "channel = 'actuator'\nkind = 'intermittent'\nstart_s = 1.0\nend_s = 3.0\n"
        "magnitude = 0.3\nduty = 0.5\n")},
     ["run", "s.toml"], ["s.toml", "faults.0", "period_s"]),
    ("period-on-a-step", {"s.toml": _fault("channel = 'actuator'\nstart_s = 1.0\nend_s = 3.0\n"
                                           "magnitude = 0.3\nperiod_s = 1.0\n")},
     ["run", "s.toml"], ["s.toml", "faults.0", "period_s"]),
    ("pulse-shorter-than-a-sample", {"s.toml": _fault(
        "channel = 'actuator'\nkind = 'intermittent'\nstart_s = 1.0\nend_s = 3.0\n"
        "magnitude = 0.3\nperiod_s = 0.01\nduty = 0.5\n")},
     ["run", "s.toml"], ["s.toml", "faults[0].duty"]),
    ("noise-on-the-actuator", {"s.toml": _fault("channel = 'actuator'\nkind = 'noise'\n"
                                                "start_s = 1.0\nend_s = 3.0\nmagnitude = 0.1\n")},
     ["run", "s.toml"], ["s.toml", "faults.0"]),
    ("noise-negative-std", {"s.toml": _fault("channel = 'sensor'\nkind = 'noise'\nstart_s = 1.0\n"
                                             "end_s = 3.0\nmagnitude = -0.01\n")},
     ["run", "s.toml"], ["s.toml", "faults.0", "magnitude"]),
    # ---------------------------------------------------------------- calibration files
    ("calibrate-unknown-field", {"short.toml": scenario(), "c.toml": CAL + "targt = 1.0\n"},
     ["calibrate", "c.toml"], ["c.toml", "calibrate.targt"]),
    ("calibrate-rate-zero", {"short.toml": scenario(),
                             "c.toml": CAL + "target_false_alarms_per_hour = 0.0\n"},
     ["calibrate", "c.toml"], ["c.toml", "calibrate.target_false_alarms_per_hour"]),
    ("calibrate-rate-nan", {"short.toml": scenario(),
                            "c.toml": CAL + "target_false_alarms_per_hour = nan\n"},
     ["calibrate", "c.toml"], ["c.toml", "calibrate.target_false_alarms_per_hour"]),
    ("calibrate-rate-above-one-per-sample",
     {"short.toml": scenario(), "c.toml": CAL + "target_false_alarms_per_hour = 1e6\n"},
     ["calibrate", "c.toml"], ["c.toml", "calibrate.target_false_alarms_per_hour", "(0, 1)"]),
    ("calibrate-no-fault-free-member", {"short.toml": scenario(),
                                        "c.toml": CAL.replace("faults = []\n", "")},
     ["calibrate", "c.toml"], ["c.toml", "faults", "no fault-free member"]),
    ("calibrate-a-member-with-faults", {"short.toml": scenario(), "c.toml": CAL.replace(
        "faults = []\n", "") + "[vary]\nfaults = [[], [{ channel = 'actuator', start_s = 8.0, "
        "end_s = 9.0, magnitude = 0.3 }]]\n"},
     ["calibrate", "c.toml"], ["c.toml", "faults", "member 1"]),
    ("calibrate-member-shorter-than-a-window", {"short.toml": scenario(),
                                                "c.toml": CAL + "window_s = 30.0\n"},
     ["calibrate", "c.toml"], ["c.toml", "calibrate.window_s"]),
    ("calibrate-persistence-zero", {"short.toml": scenario(), "c.toml": CAL + "persistence = 0\n"},
     ["calibrate", "c.toml"], ["c.toml", "calibrate.persistence"]),
    ("calibrate-unknown-method", {"short.toml": scenario(), "c.toml": CAL + "method = 'pot'\n"},
     ["calibrate", "c.toml"], ["c.toml", "calibrate.method"]),
    ("calibrate-workers-zero", {"short.toml": scenario(), "c.toml": CAL},
     ["calibrate", "c.toml", "--workers", "0"], ["--workers"]),
    ("calibrate-out-not-toml", {"short.toml": scenario(), "c.toml": CAL},
     ["calibrate", "c.toml", "--out", "t.json"], ["--out", "t.json"]),
    ("calibrate-missing-file", {}, ["calibrate", "nowhere.toml"], ["nowhere.toml"]),
    # ---------------------------------------------------------------------- benchmark
    ("benchmark-member-without-detection", {"short.toml": scenario(),
                                            "w.toml": 'scenario = "short.toml"\n'},
     ["benchmark", "--test", "w.toml"], ["w.toml", "detection"]),
    ("benchmark-estimator-twice", {}, ["benchmark", "--estimators", "ekf,ekf"],
     ["--estimators"]),
    ("benchmark-workers-zero", {}, ["benchmark", "--workers", "0"], ["--workers"]),
]


def test_every_id_is_unique():
    ids = [c[0] for c in CASES]
    assert len(set(ids)) == len(ids)


@pytest.mark.parametrize(("files", "argv", "needles"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_and_nothing_changes(tmp_path, monkeypatch, capsys,
                                                          files, argv, needles):
    assert_one_line_exit_2(tmp_path, monkeypatch, capsys, files, argv, needles)
