"""The run printer of `testbed run`: typed summary in, one line per event, reasons first."""

from __future__ import annotations

import dataclasses
import io
from pathlib import Path

import pytest
from conftest_helpers import make_record
from summary_factory import PAPER_REASON, make_run_summary, make_synthesis

from testbed.cli.run import _print_summary
from testbed.errors import BadInputError


@pytest.fixture(scope="module")
def summary():
    return make_run_summary(make_record(60))


def _printed(summary) -> list[str]:
    stream = io.StringIO()
    _print_summary(summary, Path("runs/x"), stream)
    return stream.getvalue().splitlines()


def test_typed_and_dict_summaries_print_the_same(summary):
    assert _printed(summary) == _printed(summary.to_dict())


def test_every_event_labelled_onset_or_end_at_its_time(summary):
    lines = [line for line in _printed(summary) if " s: settle " in line]
    assert len(lines) == len(summary.faults) == 4
    for line, event in zip(lines, summary.faults, strict=True):
        assert f" {event.name} {event.event:5s} at {event.time_s:6.2f} s" in line
    assert [line.split()[2] for line in lines] == ["onset", "end", "onset", "end"]


def test_infeasible_synthesis_reason_comes_first_without_nan_lines(summary):
    failure = f"no observer: synthesis infeasible: {PAPER_REASON}"
    infeasible = dataclasses.replace(summary, passed=False, failure=failure,
                                     synthesis=make_synthesis(feasible=False))
    lines = _printed(infeasible)
    assert lines[2] == f"  {failure}"
    assert lines[3] == ("  FAIL 4 fault event(s) and 8 bounded signal(s) not evaluated: "
                        "no observer")
    assert sum(failure in line for line in lines) == 1  # said once, not repeated at the end
    assert not any(" s: settle " in line or "max error after" in line for line in lines)


def test_without_paper_theorem_no_theorem_line(summary):
    lines = _printed(dataclasses.replace(summary, paper_theorem=None))
    assert not any("Theorem (31)" in line for line in lines)
    assert any("Theorem (31) at beta=0.5: INFEASIBLE" in line for line in _printed(summary))


def test_a_malformed_dict_is_a_bad_input(summary):
    data = summary.to_dict()
    del data["timing"]
    with pytest.raises(BadInputError, match="run summary: timing: missing"):
        _printed(data)
