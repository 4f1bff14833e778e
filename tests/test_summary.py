"""testbed.run.summary: the typed summary.json, its exact round trip and its field checks."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest

from testbed.errors import BadInputError
from testbed.run.summary import FaultEvent, RunSummary, SynthesisSummary, load_summary
from testbed.scenario import load_scenario

#: summary.json files written by `testbed run` before the typed summary existed (kept as
#: data: they must still load, and round-trip exactly).
DATA = Path(__file__).resolve().parent / "data" / "summaries"
BASELINE_SUMMARIES = sorted(DATA.glob("*.json"))


@pytest.fixture(scope="module")
def fresh_summary() -> dict:
    """summary.json of a fresh (short) run, as ``testbed run`` would write it."""
    from testbed.run.pipeline import run_scenario

    faults = [
        {"channel": "actuator", "start_s": 4.0, "end_s": 9.0, "magnitude": 0.3},
        {"channel": "sensor", "kind": "ramp", "start_s": 6.0, "end_s": 12.0, "magnitude": 0.05},
    ]
    scenario = load_scenario("paper", horizon_s=15.0, faults=faults,
                             bounds={"steady_after_s": 1.0})  # steady samples in 15 s
    return json.loads(run_scenario(scenario).summary.to_json())


def _paper_example() -> dict:
    return json.loads((DATA / "paper.json").read_text())


@pytest.mark.parametrize("path", BASELINE_SUMMARIES, ids=lambda p: p.stem)
def test_baseline_summaries_round_trip_exactly(path):
    data = json.loads(path.read_text())
    summary = load_summary(path)
    out = summary.to_dict()
    assert out == data
    # Same keys in the same order at every level: the file's text is the same.
    assert summary.to_json() == path.read_text()


def test_fresh_run_round_trips(fresh_summary):
    summary = RunSummary.from_dict(fresh_summary, source="fresh")
    assert summary.to_dict() == fresh_summary
    assert json.dumps(summary.to_dict()) == json.dumps(fresh_summary)
    assert isinstance(summary.synthesis, SynthesisSummary)
    assert all(isinstance(f, FaultEvent) for f in summary.faults)


def test_typed_access_matches_the_json():
    data = _paper_example()
    s = RunSummary.from_dict(data)
    assert s.passed is data["pass"]
    assert s.faults[1].event == "end" and s.faults[1].time_s == data["faults"][1]["onset_s"]
    assert s.signals["fa"].passed is data["signals"]["fa"]["pass"]
    assert s.plant.parameters == data["plant"]["parameters"]
    assert s.failure is None and "failure" not in s.to_dict()


def test_optional_fields_appear_only_when_set():
    s = RunSummary.from_dict(_paper_example())
    s.failure, s.recording = "it broke", "runs/paper/paper.rrd"
    keys = list(s.to_dict())
    assert keys[-2:] == ["failure", "recording"]
    s.paper_theorem = None
    assert "paper_theorem" not in s.to_dict()
    # ...and a summary without it still loads.
    assert RunSummary.from_dict(s.to_dict()).paper_theorem is None


def test_integers_are_accepted_as_numbers():
    data = _paper_example()
    data["sample_time_s"] = 1  # JSON has one number type; 1 and 1.0 are the same value
    s = RunSummary.from_dict(data)
    assert s.sample_time_s == 1.0 and isinstance(s.sample_time_s, float)


def _mutations():
    """(description, mutate, the field the message must name, what it must say)."""
    return [
        ("missing top-level", lambda d: d.pop("seed"), "seed", "missing"),
        ("missing nested", lambda d: d["synthesis"].pop("beta"), "synthesis.beta", "missing"),
        ("unknown key", lambda d: d.update(extra=1), "extra", "unknown field"),
        ("string for number", lambda d: d["faults"][2].update(settle_time_s="0.2"),
         "faults[2].settle_time_s", "expected a number or null, got a string"),
        ("int for bool", lambda d: d["signals"]["fa"].update({"pass": 1}),
         "signals.fa.pass", "expected true or false, got an integer"),
        ("bool for int", lambda d: d.update(seed=True), "seed", "expected an integer"),
        ("float for int", lambda d: d.update(samples=6666.5), "samples", "expected an integer"),
        ("bad literal", lambda d: d["faults"][0].update(event="start"), "faults[0].event",
         "one of 'onset', 'end'"),
        ("list for object", lambda d: d.update(plant=[]), "plant", "expected a JSON object"),
        ("null for required", lambda d: d.update(synthesis=None), "synthesis",
         "got null"),
        ("ragged gains", lambda d: d["synthesis"]["gains"][0].__setitem__(0, 1.0),
         "synthesis.gains[0][0]", "expected a list"),
        ("string in list", lambda d: d["mujoco_warnings"].append(3), "mujoco_warnings[0]",
         "expected a string"),
        ("bad parameter", lambda d: d["plant"]["parameters"].update(mass="heavy"),
         "plant.parameters.mass", "expected a number"),
    ]


@pytest.mark.parametrize("case", _mutations(), ids=lambda c: c[0])
def test_bad_field_is_one_line_naming_file_and_field(case):
    _, mutate, where, what = case
    data = copy.deepcopy(_paper_example())
    mutate(data)
    with pytest.raises(BadInputError) as info:
        RunSummary.from_dict(data, source="runs/x/summary.json")
    message = str(info.value)
    assert message.startswith(f"runs/x/summary.json: {where}: ")
    assert what in message and "\n" not in message


@pytest.mark.parametrize("data", [{}, [], "summary", 3, None], ids=repr)
def test_not_a_summary_at_all(data):
    with pytest.raises(BadInputError, match=r"^s\.json: "):
        RunSummary.from_dict(data, source="s.json")


@pytest.mark.parametrize("text", ["", "{", "[1, 2", "\xff\xfe"], ids=repr)
def test_load_summary_rejects_non_json(tmp_path, text):
    path = tmp_path / "summary.json"
    path.write_bytes(text.encode("latin-1"))
    with pytest.raises(BadInputError, match=rf"^{path}: not valid JSON"):
        load_summary(path)


def test_load_summary_missing_file(tmp_path):
    with pytest.raises(BadInputError, match="cannot read"):
        load_summary(tmp_path / "nope.json")
