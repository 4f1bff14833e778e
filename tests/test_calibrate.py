"""Threshold calibration (testbed.benchmark): the extreme-value fit, the file, a short run.

The fit is checked against a Gumbel sample whose quantile is known in closed form; the
calibration end to end on two short fault-free members (window maxima from the record,
the file read back by [detection], resuming from the journal).
"""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from testbed.benchmark.calibrate import calibrate, load_calibration
from testbed.benchmark.extreme import fit_threshold, per_window_probability
from testbed.diagnosis.detection import persistent_level, statistic
from testbed.scenario import load_scenario
from testbed.scenario.detection import load_thresholds_file
from testbed.sweep.table import read_journal
from testbed.toml_out import dumps


def test_per_window_probability_is_poisson():
    assert per_window_probability(1.0, 3600.0) == pytest.approx(1 - math.exp(-1))
    assert per_window_probability(1.0, 10.0) == pytest.approx(10 / 3600, rel=2e-3)


def test_gumbel_fit_recovers_a_known_quantile():
    rng = np.random.default_rng(1)
    mu, beta, p = 2.0, 0.3, 1e-3
    sample = rng.gumbel(mu, beta, size=4000)
    tau, info = fit_threshold(sample, p, "gumbel")
    exact = mu - beta * math.log(-math.log1p(-p))
    assert tau == pytest.approx(exact, rel=0.03)
    assert info["loc"] == pytest.approx(mu, abs=0.02) and info["scale"] == pytest.approx(
        beta, rel=0.05)
    assert info["exceed_expected"] == pytest.approx(4000 * p)


def test_empirical_needs_enough_windows_and_spreadless_maxima_give_their_value():
    with pytest.raises(ValueError, match="cannot give"):
        fit_threshold(np.arange(10.0), 1e-3, "empirical")
    tau, _ = fit_threshold(np.arange(2000.0), 0.01, "empirical")
    assert tau == pytest.approx(np.quantile(np.arange(2000.0), 0.99, method="higher"))
    assert fit_threshold(np.full(50, 0.7), 1e-3, "gumbel")[0] == pytest.approx(0.7)
    with pytest.raises(ValueError):
        fit_threshold([1.0, np.nan], 0.1)


def test_toml_round_trip():
    data = {"rule": {"statistic": "band", "persistence": 3, "cusum_drift": {}},
            "thresholds": {"ts": {"fa": 0.1, "fs": 1e-3}, "my est": {"fa": 2.0}},
            "provenance": {"note": 'a "quoted" text', "flag": True, "list": [1, 2.5],
                           "fit": {"ts": {"fa": {"n": 3, "max": 0.5}}}}}
    assert tomllib.loads(dumps(data, header="two\nlines")) == data


def _calibration_file(tmp_path):
    text = f'''scenario = "{load_scenario("paper").path}"
[set]
faults = []
horizon_s = 3.0
baselines = []
"bounds.fault_error" = {{}}
"bounds.state_error" = {{}}
[vary]
"input.phases" = [[0.0, 0.0], [1.0, 2.0]]
[calibrate]
name = "tiny"
window_s = 1.0
skip_s = 0.5
persistence = 2
'''
    (tmp_path / "c.toml").write_text(text)
    return tmp_path / "c.toml"


def test_calibration_end_to_end_and_resume(tmp_path):
    cal = load_calibration(_calibration_file(tmp_path))
    assert cal.name == "tiny" and len(cal.sweep.members) == 2
    out = tmp_path / "tiny.toml"
    result = calibrate(cal, out, tmp_path / "work", workers=1, progress=False)
    file = load_thresholds_file(out)
    assert file == result
    assert file.rule.persistence == 2 and file.conditions.sample_time_s == 0.012
    prov = file.provenance
    assert prov["members"] == 2 and prov["windows"] == 4 and prov["method"] == "gumbel"
    assert prov["fault_free_hours"] == pytest.approx(4.0 / 3600)
    assert set(file.thresholds) == {"ts"} and set(file.thresholds["ts"]) == {"fa", "fs"}
    # the window maxima are those of the decision rule on each member's record
    journal = read_journal(tmp_path / "work")
    assert len(journal) == 2
    from testbed.run.pipeline import run_scenario

    rec = run_scenario(cal.sweep.members[0].scenario).record
    k_arm = int(np.searchsorted(rec.t, 0.5 - 1e-12))
    level = persistent_level(statistic(rec.f_est[:, 0], kind="band", k_arm=k_arm), 2)
    end = int(np.searchsorted(rec.t, 1.5 - 1e-12))
    first = next(r for r in journal.values()
                 if r["maxima"]["ts"]["fa"][0] == pytest.approx(level[k_arm:end].max()))
    assert len(first["maxima"]["ts"]["fa"]) == 2
    # a second call resumes: nothing runs again, the same file
    calibrate(cal, out, tmp_path / "work", workers=1, progress=False)
    assert len((tmp_path / "work" / "rows.jsonl").read_text().splitlines()) == 2
    assert load_thresholds_file(out).thresholds == file.thresholds
