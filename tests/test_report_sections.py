"""testbed.report: estimators compared, certificate and plant-vs-model, as pure functions.

Every reference here is computed by hand from the synthetic sections built below (no
MuJoCo, no solver, no matplotlib).
"""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import pytest
from conftest_helpers import make_record
from summary_factory import make_run_summary

from testbed.report.certificate import certificate_finding
from testbed.report.claims import RunEvidence, premise_claim
from testbed.report.estimators import (
    best_of,
    comparison_findings,
    cross_peak,
    estimator_rows,
    event_settle_rows,
    own_peak,
)
from testbed.report.mismatch import plant_model_finding
from testbed.report.sections import (
    certificate_lines,
    comparison_table,
    estimator_lines,
    plant_model_lines,
)
from testbed.run.summary import (
    CertificateSummary,
    EstimatorEvent,
    EstimatorSummary,
    ModelSummary,
    RunSummary,
)

UNITS = {"fa": "V", "fs": "rad"}


def _event(name: str, onset: float, settle: float | None, fa: float, fs: float,
           event: str = "onset") -> EstimatorEvent:
    return EstimatorEvent(name=name, kind="step", event=event, onset_s=onset, magnitude=0.3,
                          band=0.015, settle_time_s=settle, peak_error={"fa": fa, "fs": fs})


def _estimator(settles: tuple[float | None, float | None, float | None], peaks, *,
               error: float, bias: float, converge: float | None, cost: float
               ) -> EstimatorSummary:
    """Three changes: fa onset at 10 s, fs onset at 12 s, fa end at 20 s."""
    (fa_on, fs_on, fa_end) = peaks
    events = [_event("fa", 10.0, settles[0], *fa_on), _event("fs", 12.0, settles[1], *fs_on),
              _event("fa", 20.0, settles[2], *fa_end, event="end")]
    slowest = None if None in settles else max(settles)
    signals = {f: {"rmse": 0.1, "max_abs_error_after_settling": error * (1 + k),
                   "mean_error_after_settling": bias * (1 + k)}
               for k, f in enumerate(("fa", "fs"))}
    return EstimatorSummary(
        events=events, peak_transient_error={"fa": 0.0, "fs": 0.0}, slowest_settle_s=slowest,
        convergence={"per_fault": {"fa": converge, "fs": converge}, "all": converge},
        signals=signals, cost_per_sample_us=cost)


@pytest.fixture(scope="module")
def summary() -> RunSummary:
    base = make_run_summary(make_record(60))
    estimators = {
        # peaks per event: (fa error, fs error); fa's own changes give 0.3 and 0.35, the
        # fs onset disturbs fa by 1.7 (the cross-coupling), fs by 0.8 (its own peak).
        "ts": _estimator((0.25, 0.24, 0.26), ((0.3, 0.1), (1.7, 0.8), (0.35, 0.2)),
                         error=0.005, bias=-0.002, converge=0.4, cost=26.0),
        "ekf": _estimator((0.06, 1.17, 0.06), ((0.3, 0.0008), (0.014, 0.05), (0.3, 0.0009)),
                          error=0.007, bias=0.001, converge=0.0, cost=149.0),
        "kalman": _estimator((0.06, None, 0.06), ((0.3, 0.002), (0.014, 0.05), (0.3, 0.002)),
                             error=0.007, bias=0.003, converge=None, cost=9.0),
    }
    return dataclasses.replace(base, estimators=estimators)


def test_sections_import_without_matplotlib():
    code = ("import sys, testbed.report.sections, testbed.report.estimators, "
            "testbed.report.certificate, testbed.report.mismatch; "
            "sys.exit('matplotlib' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_own_and_cross_peaks_split_by_the_changed_fault(summary):
    ts = summary.estimators["ts"]
    assert own_peak(ts, "fa") == 0.35  # max over the fa onset (0.3) and the fa end (0.35)
    assert cross_peak(ts, "fa") == 1.7  # fa's error after the fs onset
    assert own_peak(ts, "fs") == 0.8
    assert cross_peak(ts, "fs") == 0.2  # max over the two fa changes (0.1, 0.2)


def test_peaks_ignore_missing_values():
    e = EstimatorSummary(events=[_event("fa", 1.0, 0.1, math.nan, 0.2)],
                         peak_transient_error={}, slowest_settle_s=0.1, convergence={},
                         signals={}, cost_per_sample_us=None)
    assert own_peak(e, "fa") is None and cross_peak(e, "fa") is None
    assert own_peak(e, "fs") is None and cross_peak(e, "fs") == 0.2


def test_rows_carry_every_metric(summary):
    rows = {r.name: r for r in estimator_rows(summary)}
    assert list(rows) == ["ts", "ekf", "kalman"]
    ts, kalman = rows["ts"], rows["kalman"]
    assert ts.slowest_settle_s == 0.26 and ts.unsettled == 0 and ts.convergence_s == 0.4
    assert ts.error_after_settling == {"fa": 0.005, "fs": 0.01}
    assert ts.bias == {"fa": -0.002, "fs": -0.004}
    assert ts.cross_peak == {"fa": 1.7, "fs": 0.2}
    assert kalman.unsettled == 1 and kalman.slowest_settle_s is None
    assert ts.title == "T-S observer"


def test_rows_absent_for_an_older_summary(summary):
    assert estimator_rows(dataclasses.replace(summary, estimators=None)) is None


def test_best_of_ties_absolute_and_missing():
    assert best_of({"a": 2.0, "b": 1.0, "c": 1.0}) == ["b", "c"]
    assert best_of({"a": -0.5, "b": 0.2}, absolute=True) == ["b"]
    assert best_of({"a": -0.5, "b": 0.2}) == ["a"]
    assert best_of({"a": None, "b": math.nan}) == []
    assert best_of({"a": 0.0, "b": 1e-320}) == ["a", "b"]  # a tie within TIE_RTOL at 0


def test_event_settle_rows_match_events_across_estimators(summary):
    header, rows = event_settle_rows(summary)
    assert header == ["fault change", "ts", "ekf", "kalman"]
    assert rows == [["fa onset at 10 s", "0.25 s", "0.06 s", "0.06 s"],
                    ["fs onset at 12 s", "0.24 s", "1.17 s", "never"],
                    ["fa end at 20 s", "0.26 s", "0.06 s", "0.06 s"]]
    lone = dataclasses.replace(summary, estimators={
        "ts": summary.estimators["ts"],
        "ekf": dataclasses.replace(summary.estimators["ekf"],
                                   events=summary.estimators["ekf"].events[:1])})
    assert event_settle_rows(lone)[1][1] == ["fs onset at 12 s", "0.24 s", "n/a"]


def test_findings_name_the_winner_of_each_metric(summary):
    findings = comparison_findings(estimator_rows(summary), ["fa", "fs"], UNITS)
    by_metric = {f.split(":")[0] if not f.startswith(("fa", "fs")) else
                 ":".join(f.split(":")[:2]): f for f in findings}
    # ts is slowest at 0.26 s, ekf at 1.17 s, kalman never settled after the fs onset.
    assert by_metric["settle time (the slowest fault change)"] == (
        "settle time (the slowest fault change): **ts** (0.26 s); ekf 1.17 s, "
        "kalman never settled")
    assert "**ekf** (0 s)" in by_metric["time to converge from the initial estimate"]
    # error after settling: ts 0.005 against 0.007 for both baselines.
    assert "**ts** (0.005 V)" in by_metric["fa: error after settling"]
    # |bias|: ts 0.002, ekf 0.001, kalman 0.003: ekf wins with its signed value shown.
    assert "**ekf** (0.001 V)" in by_metric["fa: bias after settling (|mean error|)"]
    # cross-coupling in fa: ts 1.7, ekf and kalman 0.014 (a tie).
    assert "**ekf and kalman** (0.014 V); ts 1.7 V" in by_metric[
        "fa: cross-coupling peak (after the other faults' changes)"]
    assert by_metric["cost per sample"].startswith("cost per sample: **kalman** (9 µs)")


def test_findings_need_two_estimators(summary):
    rows = estimator_rows(dataclasses.replace(summary,
                                              estimators={"ts": summary.estimators["ts"]}))
    assert comparison_findings(rows, ["fa", "fs"]) == []


def test_comparison_table_bold_best_and_never(summary):
    lines = comparison_table(estimator_rows(summary), ["fa", "fs"], UNITS)
    assert lines[0] == ("| metric | T-S observer (`ts`) | extended Kalman filter (`ekf`) | "
                        "steady-state Kalman filter (`kalman`) |")
    rows = {line.split(" | ")[0][2:]: line for line in lines[2:] if line}
    assert rows["settle time (the slowest fault change)"].endswith(
        "| **0.26 s** | 1.17 s | never (1 change(s)) |")
    assert rows["fa: bias after settling (mean error)"].endswith(
        "| -0.002 V | **0.001 V** | 0.003 V |")
    assert rows["cost per sample"].endswith("| 26 µs | 149 µs | **9 µs** |")
    # 2 general rows, 4 per fault, cost: 2 + 8 + 1, after the header and the rule.
    assert len([line for line in lines if line]) == 2 + 11


def test_estimator_lines_older_and_lone_runs(summary):
    old = estimator_lines(dataclasses.replace(summary, estimators=None), UNITS)
    assert "no estimators section" in " ".join(old) and not any(x.startswith("|") for x in old)
    lone = estimator_lines(dataclasses.replace(
        summary, estimators={"ts": summary.estimators["ts"]}), UNITS)
    assert any("Only the T-S observer ran" in x for x in lone)
    assert not any(x.startswith("Where each one wins") for x in lone)
    full = estimator_lines(summary, UNITS)
    assert "Where each one wins:" in full and "| fault change | ts | ekf | kalman |" in full


# ---------------------------------------------------------------- certificate


def _certificate(**changes) -> CertificateSummary:
    fields = {"kind": "meanvalue", "region_rad": math.pi / 2, "certified": True,
              "decay": 0.9148, "reason": None, "after_s": 1.0, "left_region_at_s": None}
    return CertificateSummary(**(fields | changes))


@pytest.mark.parametrize(
    ("changes", "status", "phrase"),
    [
        ({}, "covered", "covered by a proof: decay 0.9148 per sample proven on "
                        "|θl|, |θ̂l| ≤ 1.571 rad (90.0°)"),
        ({"left_region_at_s": 12.345}, "left", "but the run left that region at t = 12.35 s"),
        ({"certified": False, "decay": None, "reason": "the LMI in P is infeasible"},
         "not certified", "no decay < 1 is proven on |θl|, |θ̂l| ≤ 1.571 rad (90.0°): the "
                          "LMI in P is infeasible"),
    ],
)
def test_certificate_finding(summary, changes, status, phrase):
    finding = certificate_finding(dataclasses.replace(summary,
                                                      certificate=_certificate(**changes)))
    assert finding.status == status and phrase in finding.text
    assert finding.covered == (status == "covered")
    table = dict(finding.rows)
    assert table["region"].startswith("|θl|, |θ̂l| ≤ 1.571 rad")
    assert table["largest |θl| of the plant in the run"] == "0.250 rad"  # the factory's 0.25
    assert table["certified decay per sample"] == ("none" if status == "not certified"
                                                   else "0.9148")


@pytest.mark.parametrize(
    ("changes", "reason"),
    [
        ({}, "an older run"),
        ({"observer": "zoh"}, "discretisation = 'zoh'"),
        ({"synthesis": "infeasible"}, "the synthesis was infeasible"),
    ],
)
def test_certificate_absent_says_why(summary, changes, reason):
    s = dataclasses.replace(summary, certificate=None)
    if changes.get("observer"):
        s = dataclasses.replace(s, observer=dataclasses.replace(s.observer,
                                                                discretisation="zoh"))
    if changes.get("synthesis"):
        s = dataclasses.replace(s, synthesis=dataclasses.replace(s.synthesis, feasible=False))
    finding = certificate_finding(s)
    assert finding.status == "absent" and finding.rows == [] and reason in finding.text
    lines = certificate_lines(s)
    assert lines[2].startswith("No certificate in summary.json") and not any(
        x.startswith("|") for x in lines)


@pytest.mark.parametrize(
    ("certificate", "verdict"),
    [
        (None, "holds in this run"),
        (_certificate(), "holds in this run, and a proof covers the whole run"),
        (_certificate(left_region_at_s=3.0), "holds in this run, not covered by a proof"),
    ],
)
def test_premise_claim_reads_the_certificate(summary, certificate, verdict):
    s = dataclasses.replace(summary, certificate=certificate)
    row = premise_claim(RunEvidence("run", "run (decay)", s, 0.1))
    assert row.verdict == verdict
    assert ("certificate:" in row.measured) == (certificate is not None)


def test_certificate_on_a_plant_that_is_not_the_model(summary):
    s = _with_model(dataclasses.replace(summary, certificate=_certificate()),
                    {"mass": 0.231}, {"mass": 0.21}, {"mass": 0.1})
    finding = certificate_finding(s)
    assert finding.status == "covered on the model" and not finding.covered
    assert finding.text.endswith("; but the proof is for the observer's model and this plant "
                                 "is not that model (mass +10.00 %)")
    row = premise_claim(RunEvidence("run", "run (decay)", s, 0.1))
    assert row.verdict == ("holds in this run; the proof covers the observer's model, not the "
                           "plant-model difference")
    same = _with_model(dataclasses.replace(summary, certificate=_certificate()),
                       {"mass": 0.21}, {"mass": 0.21}, {"mass": 0.0})
    assert certificate_finding(same).status == "covered"


# ---------------------------------------------------------------- plant vs model


def _with_model(summary: RunSummary, plant: dict, model: dict, mismatch: dict,
                unmodelled: dict | None = None, perturb: dict | None = None) -> RunSummary:
    plant_section = dataclasses.replace(summary.plant, parameters=plant, unmodelled=unmodelled,
                                        perturb=perturb)
    return dataclasses.replace(summary, plant=plant_section, model=ModelSummary(
        mjcf="mjcf/flexible_joint_robot.xml", discretisation="euler", parameters=model,
        mismatch=mismatch))


def test_plant_equal_to_model_is_one_line(summary):
    s = _with_model(summary, {"mass": 0.21, "stiffness": 0.18},
                    {"mass": 0.21, "stiffness": 0.18}, {"mass": 0.0, "stiffness": 0.0},
                    unmodelled={"motor_frictionloss": 0.0, "ctrl_range": None})
    finding = plant_model_finding(s)
    assert finding.status == "same" and "2 parameters" in finding.text
    assert not any(x.startswith("|") for x in plant_model_lines(s))


def test_plant_differs_parameters_side_by_side(summary):
    # mass +10 %: (0.231 - 0.21) / 0.21 = 0.1; link damping 0.01 where the model has 0.
    s = _with_model(summary, {"stiffness": 0.18, "mass": 0.231, "link_damping": 0.01},
                    {"stiffness": 0.18, "mass": 0.21, "link_damping": 0.0},
                    {"stiffness": 0.0, "mass": 0.1, "link_damping": None},
                    unmodelled={"link_frictionloss": 0.02, "motor_frictionloss": 0.0},
                    perturb={"scale": {"link_mass": 1.1}, "measurement_delay_samples": 2,
                             "input_delay_samples": 0})
    finding = plant_model_finding(s)
    assert finding.status == "differ"
    assert finding.text == ("plant ≠ model: mass +10.00 %, link_damping model 0, plant 0.01, "
                            "link_frictionloss = 0.02, measurement_delay_samples = 2")
    assert finding.rows == [["mass", "0.231", "0.21", "+10.00 %"],
                            ["link_damping", "0.01", "0", "model 0, plant 0.01"],
                            ["stiffness", "0.18", "0.18", "+0.00 %"]]
    lines = plant_model_lines(s)
    assert "| parameter | plant (MuJoCo) | model (observer) | mismatch |" in lines
    assert "| measurement_delay_samples | 2 |" in lines


def test_plant_model_absent_for_an_older_summary(summary):
    finding = plant_model_finding(dataclasses.replace(summary, model=None))
    assert finding.status == "absent" and "no model section" in finding.text


def test_findings_say_all_equal_when_every_estimator_ties(summary):
    ts = summary.estimators["ts"]
    rows = estimator_rows(dataclasses.replace(summary, estimators={"ts": ts, "copy": ts}))
    findings = comparison_findings(rows, ["fa"], UNITS)
    assert findings[0] == "settle time (the slowest fault change): all equal (0.26 s)"
    assert all(": all equal (" in f for f in findings)
