"""``testbed tune``: the objective, the held-out sets, the outputs, resuming, bad input."""

from __future__ import annotations

import hashlib
import math
import shutil
import tomllib
from pathlib import Path

import pytest

from testbed.cli import main
from testbed.sweep.spec import load_sweep
from testbed.tune import load_tune
from testbed.tune.objective import Objective, member_objective, member_terms, objective
from testbed.tune.spec import member_identity, shared_members

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "tests" / "data" / "tune"
BENCHMARK = REPO / "scenarios" / "benchmark"


# ------------------------------------------------------------------------ the objective
def _metrics(settle=(0.1, 0.2), steady=(0.003, 0.001), cross=(0.06, 0.002)):
    """Two events (fa onset at 1 s, fs onset at 3 s) of a 10 s member with steps fa 0.3 V,
    fs 0.05 rad."""
    return {"failure": None, "steady": {"fa": steady[0], "fs": steady[1]}, "horizon_s": 10.0,
            "events": [
                {"name": "fa", "event": "onset", "onset_s": 1.0, "magnitude": 0.3,
                 "settle_time_s": settle[0], "peak_error": {"fa": 0.3, "fs": cross[1]}},
                {"name": "fs", "event": "onset", "onset_s": 3.0, "magnitude": -0.05,
                 "settle_time_s": settle[1], "peak_error": {"fa": cross[0], "fs": 0.05}}]}


def test_the_objective_is_the_documented_formula():
    obj = Objective()
    terms = member_terms(_metrics(), obj)
    assert terms["settle"] == 0.2
    assert terms["steady"] == pytest.approx((0.003 / 0.3 + 0.001 / 0.05) / 2)
    assert terms["cross"] == pytest.approx(max(0.06 / 0.3, 0.002 / 0.05))
    expected = 0.2 / 0.3 + 20 * terms["steady"] + terms["cross"]
    assert member_objective(_metrics(), obj) == pytest.approx(expected)
    slower = _metrics(settle=(0.1, 0.6))
    assert objective([_metrics(), slower], obj) == pytest.approx(
        (expected + expected + 0.4 / 0.3) / 2)


def test_an_unsettled_event_or_a_failed_member_is_charged():
    obj = Objective()
    # Never settled: charged the time to the next event (fa at 1 s, fs at 3 s: 2 s), or
    # to the end of the run (fs at 3 s, horizon 10 s: 7 s), more than any settle time.
    assert member_terms(_metrics(settle=(None, 0.1)), obj)["settle"] == 2.0
    assert member_terms(_metrics(settle=(0.1, None)), obj)["settle"] == 7.0
    assert member_terms(_metrics(settle=(1.9, 0.1)), obj)["settle"] < 2.0
    assert member_objective({"failure": "diverged"}, obj) == obj.failed
    assert member_objective(_metrics(steady=(None, 0.001)), obj) == obj.failed
    assert member_objective(_metrics(steady=(math.nan, 0.001)), obj) == obj.failed


def test_a_channel_without_a_fault_is_scaled_by_the_objective_s_scale():
    m = _metrics()
    m["events"] = m["events"][:1]  # only fa: fs's cross term is scaled by scale.fs
    obj = Objective(scale={"fa": 0.3, "fs": 0.01})
    assert member_terms(m, obj)["cross"] == pytest.approx(0.002 / 0.01)


# ------------------------------------------------------------------------ the sets
def test_no_design_member_is_a_test_member():
    design, test = load_sweep(BENCHMARK / "design.toml"), load_sweep(BENCHMARK / "test.toml")
    assert len(design.members) >= 8 and len(test.members) >= 40
    assert shared_members(design, test) == []
    design_ids = {member_identity(m.scenario) for m in design.members}
    assert not design_ids & {member_identity(m.scenario) for m in test.members}
    # The check can fail: a set shares every member with itself.
    assert len(shared_members(design, design)) == len(design.members)


def test_the_shipped_tune_file_loads():
    spec = load_tune(REPO / "scenarios" / "tune" / "default.toml")
    assert spec.estimators == ("ekf", "kalman", "ts")
    assert spec.test is not None and spec.design.path.name == "design.toml"


# ------------------------------------------------------------------------ running
def _copy_data(tmp_path: Path) -> Path:
    folder = tmp_path / "data"
    shutil.copytree(DATA, folder)
    return folder / "tune.toml"


def _run(argv: list[str]) -> int:
    return main(["tune", *argv, "--workers", "1", "--quiet"])


def test_a_tune_writes_settings_with_provenance_and_the_report(tmp_path):
    tune = _copy_data(tmp_path)
    out = tmp_path / "out"
    assert _run([str(tune), "--out", str(out)]) == 0
    for name in ("kalman", "ts"):
        data = tomllib.loads((out / "settings" / f"{name}.toml").read_text())
        assert set(data) == {"settings", "provenance"}
        prov = data["provenance"]
        assert prov["design_members"] == 2 and prov["trials"] == 2
        assert prov["best_trial"] in (0, 1) and prov["tune_file"].endswith("tune.toml")
        for key in ("design_set", "budget", "objective", "optuna_version", "date"):
            assert prov[key]
        assert data["settings"]  # the settings themselves
    assert (out / "tune.md").read_text().startswith("# Tune `tune`")
    assert (out / "objective.png").read_bytes()[:4] == b"\x89PNG"


def _trials(out: Path) -> dict:
    import optuna
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    storage = JournalStorage(JournalFileBackend(str(out / "journal.log")))
    return {s.study_name: [(t.number, t.state.name, t.value, t.params)
                           for t in optuna.load_study(study_name=s.study_name,
                                                      storage=storage).trials]
            for s in storage.get_all_studies()}


def test_an_interrupted_tune_resumes_to_the_same_trials(tmp_path, monkeypatch):
    import testbed.tune.run as tune_run

    tune = _copy_data(tmp_path)
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert _run([str(tune), "--out", str(whole), "--trials", "3"]) == 0
    calls = {"n": 0}
    real = tune_run.append_row

    def interrupt_after_five(fh, row):
        calls["n"] += 1
        if calls["n"] == 6:  # inside round 1: trial 1 of a study is left running
            raise KeyboardInterrupt
        real(fh, row)

    monkeypatch.setattr(tune_run, "append_row", interrupt_after_five)
    assert _run([str(tune), "--out", str(cut), "--trials", "3"]) == 130
    states = {t[1] for ts in _trials(cut).values() for t in ts}
    assert "RUNNING" in states and not (cut / "tune.md").exists()
    monkeypatch.setattr(tune_run, "append_row", real)
    assert _run([str(tune), "--out", str(cut), "--trials", "3"]) == 0
    assert _trials(cut) == _trials(whole)
    assert (cut / "settings" / "ts.toml").read_text().split("date =")[0] == \
        (whole / "settings" / "ts.toml").read_text().split("date =")[0]


# ------------------------------------------------------------------------ bad input
def _digest(folder: Path) -> str:
    h = hashlib.sha256()
    for p in sorted(folder.rglob("*")):
        h.update(str(p.relative_to(folder)).encode())
        if p.is_file():
            h.update(p.read_bytes())
    return h.hexdigest()


BAD = [
    ("unknown-field", {"tune.toml": ("", "colour = 'red'\n")}, [], ["tune.toml", "colour"]),
    ("unknown-estimator", {"tune.toml": ('estimators = ["kalman", "ts"]',
                                         'estimators = ["ukf"]')}, [],
     ["tune.toml", "estimators", "ukf"]),
    ("empty-design-set", {"design.toml": ("[0.3, -0.2]", "[]")}, [],
     ["tune.toml", "design", "empty"]),
    ("no-design-file", {"tune.toml": ('design = "design.toml"', 'design = "none.toml"')}, [],
     ["tune.toml", "design"]),
    ("zero-trials", {"tune.toml": ("trials = 2", "trials = 0")}, [], ["tune.toml", "trials"]),
    ("zero-trials-flag", {}, ["--trials", "0"], ["--trials"]),
    ("test-member-in-design", {"test.toml": ("[0.15, 0.4]", "[0.15, -0.2]")}, [],
     ["tune.toml", "design", "test set"]),
    ("unknown-tunable", {"tune.toml": ('method = { choices = ["decay"] }', 'gamma = 0.1')},
     [], ["tune.toml", "space.ts.gamma"]),
    ("bad-range", {"tune.toml": ('method = { choices = ["decay"] }',
                                 'beta = { low = 0.99, high = 0.9 }')}, [],
     ["tune.toml", "space.ts.beta"]),
    ("bad-objective", {"tune.toml": ("seed = 3\n", "seed = 3\n[objective]\nsettle = -1\n")},
     [], ["tune.toml", "objective.settle"]),
]


@pytest.mark.parametrize(("edits", "flags", "needles"), [c[1:] for c in BAD],
                         ids=[c[0] for c in BAD])
def test_a_bad_tune_file_is_exit_2_with_one_line_and_nothing_written(
        tmp_path, monkeypatch, capsys, edits, flags, needles):
    tune = _copy_data(tmp_path)
    for name, (old, new) in edits.items():
        path = tune.parent / name
        text = path.read_text()
        assert old in text
        path.write_text(text.replace(old, new) if old else new + text)
    monkeypatch.chdir(tmp_path)
    before = _digest(tmp_path)
    assert main(["tune", str(tune), *flags]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert all(n in err[0] for n in needles), err[0]
    assert "Traceback" not in err[0]
    assert _digest(tmp_path) == before  # runs/ not even created


def test_a_member_scored_on_the_worker_s_cached_trace_equals_a_fresh_run():
    from testbed.sweep.worker import run_cached
    from testbed.tune import worker
    from testbed.tune.objective import member_metrics
    from testbed.tune.space import apply_settings, search_space

    member = load_sweep(DATA / "design.toml").members[0]
    space = search_space(DATA / "tune.toml", "kalman", {})
    for walk in (1e-2, 3e-2):  # the second run reuses the first one's trace
        scenario = apply_settings(member.scenario, space, {"fa_walk_std": walk})
        fresh = member_metrics(run_cached(scenario).summary.to_dict(), "kalman")
        cached = worker.evaluate_member(scenario, "kalman")
        assert worker.plant_key(scenario) in worker._TRACES
        for wall_clock in ("cost_per_sample_us", "cpu_s"):
            fresh.pop(wall_clock, None), cached.pop(wall_clock)
        assert cached == fresh


def test_the_comparison_table_gives_median_and_worst_and_counts_failures():
    from testbed.tune.compare import markdown_table, summarise

    members = [{"x": {**_metrics(settle=(0.1, s)), "cost_per_sample_us": 10.0}}
               for s in (0.2, 0.4, 0.3)] + [{"x": {"failure": "diverged"}}]
    summary = summarise(members, Objective())["x"]
    assert summary["settle"] == (0.35, math.inf)  # median of 0.2, 0.3, 0.4, inf
    assert summary["cost"] == (10.0, 10.0)        # a failed run has no cost
    assert summary["cross_fa"][0] == pytest.approx(0.06)
    assert summary["failed"] == (1, 4) and summary["settled"] == (6, 6)
    assert summary["settle_fa"] == (0.1, math.inf)
    table = markdown_table({"x": summary})
    assert "| x | 0.35 / never | 0.1 / never |" in table and "| 6 of 6 | 1 of 4 |" in table


@pytest.mark.parametrize("name", ["ekf", "kalman", "ts"])
def test_the_shipped_tuned_settings_say_where_they_come_from(name):
    from testbed.estimators.registry import resolve

    data = tomllib.loads((REPO / "testbed" / "estimators" / "tuned" / f"{name}.toml")
                        .read_text())
    prov, settings = data["provenance"], data["settings"]
    for key in ("tune_file", "design_set", "budget", "objective", "best_trial", "best_value",
                "optuna_version", "date"):
        assert key in prov, key
    assert (REPO / prov["tune_file"]).is_file() and (REPO / prov["design_set"]).is_file()
    assert prov["tune_file"] == "scenarios/tune/default.toml"
    assert set(settings) <= set(resolve(name).tunables)
