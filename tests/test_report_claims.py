"""testbed.report.claims: each claim's verdict from typed summaries, without matplotlib."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from conftest_helpers import make_record
from summary_factory import make_run_summary, make_synthesis, replace_event

from testbed.report.claims import (
    ABOUT_FACTOR,
    CLAIMED_SETTLE_S,
    RunEvidence,
    claim_rows,
    max_weight_mismatch,
    premise_claim,
    settling_claim,
    theorem_claims,
)
from testbed.run.summary import RunSummary


@pytest.fixture(scope="module")
def summary() -> RunSummary:
    return make_run_summary(make_record(60), settle_s=0.24)


def _evidence(summary: RunSummary, label: str = "run", mismatch: float | None = 0.1):
    return RunEvidence(label=label, tag=f"{label} (decay)", summary=summary,
                       weight_mismatch=mismatch)


def test_claims_import_without_matplotlib():
    code = ("import sys, testbed.report.claims, testbed.report.markdown; "
            "sys.exit('matplotlib' in sys.modules)")
    assert subprocess.run([sys.executable, "-c", code], check=False).returncode == 0


def test_weight_mismatch_ignores_nan_and_is_none_without_estimate():
    mu_true = np.array([[0.2, 0.8], [0.5, 0.5], [0.1, 0.9]])
    mu_est = np.array([[0.25, 0.75], [np.nan, np.nan], [0.4, 0.6]])
    assert max_weight_mismatch(mu_true, mu_est) == pytest.approx(0.3, abs=1e-15)  # |0.1-0.4|
    assert max_weight_mismatch(mu_true, np.full_like(mu_true, np.nan)) is None


def test_theorem_infeasible_once_for_all_runs(summary):
    rows = theorem_claims([_evidence(summary, "a"), _evidence(summary, "b")])
    (row,) = rows
    assert row.run == "all runs" and "feasible: no" in row.measured
    assert row.verdict.startswith("**not reproduced**")


def test_theorem_outcomes_grouped(summary):
    feasible = dataclasses.replace(summary, paper_theorem=make_synthesis("paper", 0.5))
    absent = dataclasses.replace(summary, paper_theorem=None)
    rows = theorem_claims([_evidence(summary, "a"), _evidence(feasible, "b"),
                           _evidence(absent, "c")])
    assert [(r.run, r.verdict) for r in rows] == [
        ("a", "**not reproduced**: the LMI (31) is infeasible"),
        ("b", "reproduced"),
        ("c", "n/a"),
    ]


@pytest.mark.parametrize(
    ("settle_s", "bound_s", "verdict"),
    [
        (0.24, 0.6, "consistent"),
        (ABOUT_FACTOR * CLAIMED_SETTLE_S, 0.6, "consistent"),  # the edge counts as "about"
        (0.5, 0.6, "slower than 0.3 s, within the testbed bound"),
        (0.7, 0.6, "**not reproduced**: slower than claimed"),
    ],
)
def test_settling_verdict_by_worst_time(summary, settle_s, bound_s, verdict):
    s = summary
    for k in range(len(s.faults)):
        s = replace_event(s, k, settle_time_s=0.1, settle_bound_s=bound_s)
    s = replace_event(s, 2, settle_time_s=settle_s)
    row = settling_claim(_evidence(s))
    assert row.verdict == verdict
    assert f"over {len(s.faults)} fault event(s): {settle_s:.3g} s" in row.measured


def test_settling_never_settled_and_no_observer(summary):
    unsettled = replace_event(summary, 0, settle_time_s=None)
    row = settling_claim(_evidence(unsettled))
    assert "1 never settled" in row.measured and "never settled" in row.verdict
    nan = replace_event(summary, 0, settle_time_s=float("nan"))
    assert settling_claim(_evidence(nan)).verdict == row.verdict  # NaN is no settle time
    infeasible = dataclasses.replace(summary, synthesis=make_synthesis(feasible=False))
    assert settling_claim(_evidence(infeasible)).verdict.startswith("n/a: no observer")
    none = dataclasses.replace(summary, faults=[])
    assert settling_claim(_evidence(none)).verdict == "n/a"


@pytest.mark.parametrize(
    ("changes", "mismatch", "verdict"),
    [
        ({}, 0.1, "holds in this run"),
        ({"passed": False}, 0.1, "**not reproduced**: the run failed its checks"),
        ({"sector_ok": False}, 0.1, "**not covered**: the run left the sector"),
        ({}, None, "n/a: no observer estimate in this run"),
    ],
)
def test_premise_claim(summary, changes, mismatch, verdict):
    row = premise_claim(_evidence(dataclasses.replace(summary, **changes), mismatch=mismatch))
    assert row.verdict == verdict
    assert f"= {'n/a' if mismatch is None else format(mismatch, '.3g')};" in row.measured


def test_claim_rows_order(summary):
    rows = claim_rows([_evidence(summary, "a"), _evidence(summary, "b")])
    assert [r.number for r in rows] == ["1", "2", "2", "3", "3"]
    assert all(len(r.cells()) == 5 for r in rows)
