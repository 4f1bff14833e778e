"""``testbed sweep``: members, bad sweep files, rows, resume, and the three executors.

The sweeps here are tiny (3 s horizons, a handful of members, 2 workers): they test the
machinery, not the observer. Reference for a row: the member's own ``run_scenario``.
"""

from __future__ import annotations

import importlib
import itertools
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest_helpers import REPO

from testbed.cli import main
from testbed.run.pipeline import run_scenario
from testbed.sweep.run import run_sweep
from testbed.sweep.spec import check_path, load_sweep, set_dotted
from testbed.sweep.table import JOURNAL, WALL_CLOCK_COLUMNS, read_table, summary_row

# Every member: a 3 s run with one actuator step on [1, 2) s, a little encoder noise (so
# that the seed matters), and bounds that a 3 s run can be judged by.
TINY_BASE = """scenario = "paper"
[set]
horizon_s = 3.0
faults = [{ channel = "actuator", start_s = 1.0, end_s = 2.0, magnitude = 0.3 }]
"sampling.sensors.link_angle.noise_std" = 1e-5
"bounds.transient_s" = 0.5
"bounds.steady_after_s" = 0.5
"bounds.fault_error" = { fa = 0.02 }
"bounds.state_error" = {}
"""
# Four members: beta 0.9 passes (settles in ~0.26 s), 0.95 does not (~0.34 s > 0.3 s).
TINY_VARY = '[vary]\n"observer.beta" = [0.9, 0.95]\nseed = [0, 1]\n'


def write_sweep(tmp_path: Path, body: str, name: str = "tiny") -> Path:
    path = tmp_path / f"{name}.toml"
    path.write_text(body)
    return path


def without_wall_clock(table):
    return table.drop([c for c in WALL_CLOCK_COLUMNS if c in table.column_names])


@pytest.fixture(scope="module")
def tiny_local(tmp_path_factory):
    """The four-member sweep on the local process pool (2 workers): the reference table."""
    tmp = tmp_path_factory.mktemp("tiny")
    sweep = load_sweep(write_sweep(tmp, TINY_BASE + TINY_VARY))
    outcome = run_sweep(sweep, tmp / "out", workers=2, progress=False)
    return sweep, outcome, tmp / "out"


# ----------------------------------------------------------------------------- members
def test_dotted_paths_are_checked_against_the_schema_and_set_in_the_raw_table():
    for good in ("plant.perturb.scale.link_mass", "faults.0.magnitude", "observer.beta",
                 "sampling.sensors.link_angle.noise_std", "input.amplitudes", "seed"):
        check_path(good)
    for bad in ("observer.bta", "plant.perturb.scale.lnk_mass", "seed.x", "faults.x.magnitude",
                "sampling.sensors.elbow.noise_std", "path"):
        with pytest.raises(ValueError):
            check_path(bad)
    data = {"faults": [{"magnitude": 0.3}], "observer": {"beta": 0.9}}
    set_dotted(data, "plant.perturb.scale.link_mass", 1.1)  # tables created on the way
    set_dotted(data, "faults.0.magnitude", 0.5)
    set_dotted(data, "observer.beta", 0.8)
    assert data == {"faults": [{"magnitude": 0.5}], "observer": {"beta": 0.8},
                    "plant": {"perturb": {"scale": {"link_mass": 1.1}}}}
    with pytest.raises(ValueError, match="no index 3"):
        set_dotted(data, "faults.3.magnitude", 0.1)


def test_members_are_grid_times_samples_times_repetitions(tmp_path):
    body = "repetitions = 2\n" + TINY_BASE + """[vary]
"observer.beta" = [0.9, 0.95]
"faults.0.magnitude" = [0.2, 0.3]
[sample]
members = 3
seed = 7
"bounds.band_rel" = { low = 0.04, high = 0.06 }
"observer.margin" = { low = 1e-6, high = 1e-4, log = true }
"""
    sweep = load_sweep(write_sweep(tmp_path, body))
    assert len(sweep.members) == 2 * 2 * 3 * 2
    assert sweep.varied == ("observer.beta", "faults.0.magnitude", "bounds.band_rel",
                            "observer.margin", "seed")
    # The draws by hand: one generator, keys in file order, member after member.
    rng = np.random.default_rng(7)
    draws = [(rng.uniform(0.04, 0.06), np.exp(rng.uniform(np.log(1e-6), np.log(1e-4))))
             for _ in range(3)]
    expected = [(b, m, *d, r) for (b, m), d, r in itertools.product(
        itertools.product([0.9, 0.95], [0.2, 0.3]), draws, range(2))]
    for member, values in zip(sweep.members, expected, strict=True):
        assert tuple(member.values.values()) == pytest.approx(values, rel=1e-12)
        s = member.scenario
        assert (s.observer.beta, s.faults[0].magnitude, s.bounds.band_rel,
                s.observer.margin, s.seed) == pytest.approx(values)
        assert s.horizon_s == 3.0  # [set] reaches every member
    assert len({m.key for m in sweep.members}) == len(sweep.members)
    # The same file gives the same members and keys (resume depends on it).
    assert [m.key for m in load_sweep(sweep.path).members] == [m.key for m in sweep.members]


def test_sampled_choices_follow_the_seeded_generator(tmp_path):
    body = ('scenario = "paper"\n[sample]\nmembers = 6\nseed = 3\n'
            '"observer.method" = { choices = ["decay", "l2", "noise"] }\n')
    sweep = load_sweep(write_sweep(tmp_path, body))
    rng = np.random.default_rng(3)
    expected = [["decay", "l2", "noise"][int(rng.integers(3))] for _ in range(6)]
    assert [m.scenario.observer.method for m in sweep.members] == expected
    # A choice drawn twice is the same scenario: the same key (run once, rows shared).
    keys = {}
    for m in sweep.members:
        keys.setdefault(m.scenario.observer.method, set()).add(m.key)
    assert all(len(k) == 1 for k in keys.values())


BAD_SWEEPS = {
    "unknown dotted path": ('[vary]\n"plant.perturb.scale.lnk_mass" = [1.0]\n',
                            "vary.plant.perturb.scale.lnk_mass"),
    "unknown observer field": ('[vary]\n"observer.bta" = [0.9]\n', "vary.observer.bta"),
    "empty list": ("[vary]\nseed = []\n", "vary.seed"),
    "empty range": ('[sample]\nmembers = 3\n"faults.0.magnitude" = { low = 0.5, high = 0.1 }\n',
                    "sample.faults.0.magnitude"),
    "rejected by the schema": ('[vary]\n"observer.beta" = [0.9, 1.5]\n', "vary.observer.beta"),
    "zero magnitude": ('[vary]\n"faults.0.magnitude" = [0.1, 0.0]\n', "vary.faults.0.magnitude"),
    "zero samples": ('[sample]\nmembers = 0\n"faults.0.magnitude" = { low = 0.1, high = 0.5 }\n',
                     "sample.members"),
    "no such list entry": ('[vary]\n"faults.7.magnitude" = [0.1]\n', "vary.faults.7.magnitude"),
    "unknown top-level key": ("[varry]\nseed = [1]\n", "varry"),
    "seed twice": ("repetitions = 2\n[vary]\nseed = [1, 2]\n", "repetitions"),
    "a [set] value the schema rejects": ('[set]\n"observer.beta" = 2.0\n', "set.observer.beta"),
}


@pytest.mark.parametrize("case", list(BAD_SWEEPS))
def test_bad_sweep_file_exit_2_one_line_naming_file_and_field_nothing_written(
        tmp_path, capsys, case):
    body, field = BAD_SWEEPS[case]
    path = write_sweep(tmp_path, 'scenario = "paper"\n' + body, name="bad")
    out = tmp_path / "never"
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and f" {field}:" in err, err
    assert not out.exists()


def test_an_mjcf_the_plant_refuses_is_bad_input_before_any_run(tmp_path, capsys):
    broken = tmp_path / "broken.xml"
    broken.write_text("<mujoco><worldbody><body name='x'>")  # not even well-formed XML
    path = write_sweep(tmp_path, f'scenario = "paper"\n[vary]\n"plant.mjcf" = ["{broken}"]\n')
    out = tmp_path / "never"
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(path) in err and "member 0" in err, err
    assert not out.exists()


def test_a_bad_member_is_named_with_its_values(tmp_path, capsys):
    path = write_sweep(tmp_path, 'scenario = "paper"\n[vary]\n"observer.beta" = [0.9, 1.5]\n')
    assert main(["sweep", str(path), "--out", str(tmp_path / "never")]) == 2
    assert "member 1 (observer.beta=1.5)" in capsys.readouterr().err


# -------------------------------------------------------------------------------- rows
def test_each_row_is_its_members_own_run(tiny_local):
    sweep, outcome, _out = tiny_local
    assert [r["member"] for r in outcome.rows] == [0, 1, 2, 3]
    for member, row in zip(sweep.members, outcome.rows, strict=True):
        own = summary_row(run_scenario(member.scenario).summary.to_dict(),
                          member.scenario.fault_names)
        for column, value in own.items():
            if column not in WALL_CLOCK_COLUMNS:
                assert row[column] == value, column
        assert row["observer.beta"] == member.values["observer.beta"]
        assert row["meets_expectation"] == row["pass"]  # every member expects a pass
    # beta 0.9 settles within 0.3 s, 0.95 does not (the module docstring's numbers)
    assert [r["pass"] for r in outcome.rows] == [True, True, False, False]
    assert outcome.rows[2]["failure"].startswith("fa onset at 1 s: settled in")
    assert outcome.exit_code == 1


def test_table_files_report_and_plots(tiny_local):
    _sweep, _outcome, out = tiny_local
    import pyarrow.csv as pacsv

    parquet = read_table(out)
    assert parquet.num_rows == 4 and parquet.column("member").to_pylist() == [0, 1, 2, 3]
    csv = pacsv.read_csv(out / "table.csv")
    assert csv.column("key").to_pylist() == parquet.column("key").to_pylist()
    assert csv.column("pass").to_pylist() == parquet.column("pass").to_pylist()
    md = (out / "sweep.md").read_text()
    assert "- passed: 2 (50.0%)" in md and "| `settle_s.fa.onset.0` | 0 |" in md
    assert "| 0.95 | 2 | 0 | 0% |" in md  # pass rate by observer.beta
    pngs = sorted(p.name for p in (out / "plots").iterdir())
    assert pngs == ["metrics_observer.beta.png", "metrics_seed.png",
                    "pass_map_observer.beta__seed.png"]
    for name in pngs:
        assert (out / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_exit_0_when_every_member_meets_its_expectation_and_rrd_on_request(tmp_path):
    body = (TINY_BASE + 'expect = "fail"  # in [set]: every member\n'
            + '[vary]\n"observer.beta" = [0.95]\nseed = [0, 1, 0]\n')
    path = write_sweep(tmp_path, body)
    out = tmp_path / "o"
    assert main(["sweep", str(path), "--out", str(out), "--workers", "1", "--rrd",
                 "--quiet"]) == 0
    table = without_wall_clock(read_table(out)).to_pylist()
    # Members 0 and 2 are the same scenario: one run, one journal line, the same row.
    assert len((out / JOURNAL).read_text().splitlines()) == 2
    assert table[0]["key"] == table[2]["key"] != table[1]["key"]
    assert {**table[0], "member": 2} == table[2]
    names = sorted(p.name for p in (out / "members").iterdir())
    assert names == sorted({f"{r['key']}.rrd" for r in table})


def test_an_out_dir_with_other_files_is_refused_and_left_alone(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    path = write_sweep(tmp_path, TINY_BASE + TINY_VARY)
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 2
    assert "notes.txt" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


def test_every_shipped_sweep_file_loads():
    files = sorted((REPO / "scenarios" / "sweeps").glob("*.toml"))
    assert files
    for path in files:
        sweep = load_sweep(path)
        assert sweep.members and sweep.varied, path


# ------------------------------------------------------------------------------ resume
def test_rerun_skips_done_members_and_a_cut_journal_resumes_to_the_same_table(
        tiny_local, tmp_path):
    sweep, _outcome, out = tiny_local
    again = run_sweep(sweep, out, workers=2, progress=False, report=False)
    assert (again.ran, again.resumed) == (0, 4)
    # A sweep killed midway: two rows on disk and a line cut short in the middle.
    cut = tmp_path / "cut"
    cut.mkdir()
    lines = (out / JOURNAL).read_text().splitlines()
    (cut / JOURNAL).write_text("\n".join(lines[:2]) + "\n" + lines[2][:40])
    resumed = run_sweep(sweep, cut, workers=2, progress=False, report=False)
    assert (resumed.ran, resumed.resumed) == (2, 2)
    assert without_wall_clock(read_table(cut)).equals(without_wall_clock(read_table(out)))


def test_ctrl_c_midway_keeps_the_finished_rows_and_resumes_to_the_same_table(tmp_path):
    # Member 1 runs 50 s (about 1.5 s of CPU), the others 3 s: the interruption comes
    # when two short members are on disk, while the long one is still in flight.
    body = (TINY_BASE.replace("horizon_s = 3.0\n", "")
            + "[vary]\nhorizon_s = [3.0, 50.0, 3.012, 3.024, 3.036]\n")
    path = write_sweep(tmp_path, body)
    out = tmp_path / "interrupted"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen([sys.executable, "-m", "testbed", "sweep", str(path), "--out",
                             str(out), "--workers", "2", "--quiet"], env=env,
                            start_new_session=True, stderr=subprocess.PIPE, text=True,
                            # A shell's background job ignores SIGINT and passes that on:
                            # give the sweep the default handler a terminal's process has.
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    journal = out / JOURNAL
    deadline = time.monotonic() + 60
    while not (journal.is_file() and len(journal.read_text().splitlines()) >= 2):
        assert proc.poll() is None and time.monotonic() < deadline, "sweep ended early"
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    done = read_table(out)
    assert 2 <= done.num_rows < 5
    assert 1 not in done.column("member").to_pylist()  # the long member was in flight
    sweep = load_sweep(path)
    resumed = run_sweep(sweep, out, workers=2, progress=False, report=False)
    assert resumed.resumed == done.num_rows and resumed.ran == 5 - done.num_rows
    whole = run_sweep(sweep, tmp_path / "whole", workers=1, progress=False, report=False)
    assert whole.ran == 5
    assert without_wall_clock(read_table(out)).equals(
        without_wall_clock(read_table(tmp_path / "whole")))


# --------------------------------------------------------------------------- executors
@pytest.mark.parametrize("executor, module", [("dask", "distributed"), ("ray", "ray")])
def test_the_table_is_the_same_on_dask_and_ray(tiny_local, tmp_path, executor, module):
    importlib.import_module(module)  # installed by .[dev]: a missing one fails, not skips
    sweep, _, reference = tiny_local
    out = tmp_path / executor
    outcome = run_sweep(sweep, out, executor=executor, workers=2, progress=False,
                        report=False)
    assert outcome.ran == 4
    assert without_wall_clock(read_table(out)).equals(without_wall_clock(read_table(reference)))


def test_address_only_for_a_cluster_executor(tmp_path, capsys):
    path = write_sweep(tmp_path, TINY_BASE + TINY_VARY)
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--address", "auto"]) == 2
    assert "--address" in capsys.readouterr().err


# ---------------------------------------------------------------------- synthesis cache
def test_synthesis_key_is_the_nominal_model_and_observer_settings_only():
    from testbed.scenario import load_scenario
    from testbed.sweep.worker import synthesis_key

    base = load_scenario("paper")
    same = [load_scenario("paper", seed=3), load_scenario("paper", horizon_s=70.0),
            load_scenario("paper", plant={"perturb": {"scale": {"link_mass": 1.1}}}),
            load_scenario("paper", observer={"premise": "measured"})]
    other = [load_scenario("paper", observer={"beta": 0.95}),
             load_scenario("paper", observer={"discretisation": "zoh"}),
             load_scenario("paper", sampling={"sample_time_s": 0.01}),
             load_scenario("paper", sampling={"outputs": ["motor_angle", "link_angle"]})]
    assert all(synthesis_key(s) == synthesis_key(base) for s in same)
    assert len({synthesis_key(s) for s in [base, *other]}) == 1 + len(other)


def test_a_worker_reuses_the_synthesis_of_its_key(monkeypatch):
    from testbed.scenario import load_scenario
    from testbed.sweep import worker as sweep_worker

    calls = []

    def fake_run(scenario, *, synthesis=None, certificate=None):
        calls.append((synthesis, certificate))
        return type("Result", (), {"synthesis": ("gains for", scenario.observer.beta),
                                   "certificate": ("proof for", scenario.observer.beta)})()

    monkeypatch.setattr(sweep_worker, "run_scenario", fake_run)
    monkeypatch.setattr(sweep_worker, "_SYNTHESES", {})
    for scenario in (load_scenario("paper"), load_scenario("paper", seed=1),
                     load_scenario("paper", observer={"beta": 0.95}),
                     load_scenario("paper", observer={"beta": 0.95}, seed=2)):
        sweep_worker.run_cached(scenario)
    assert calls == [(None, None), (("gains for", 0.9), ("proof for", 0.9)),
                     (None, None), (("gains for", 0.95), ("proof for", 0.95))]


def test_a_cached_synthesis_gives_the_uncached_run_bit_for_bit(monkeypatch):
    """The cache is an optimisation only: the second member with the same key (its gains
    and certificate reused) has the summary an uncached run of it has."""
    from testbed.run.pipeline import run_scenario
    from testbed.scenario import load_scenario
    from testbed.sweep import worker as sweep_worker

    monkeypatch.setattr(sweep_worker, "_SYNTHESES", {})
    short = {"horizon_s": 3.0, "baselines": ["kalman"], "bounds": {"steady_after_s": 0.5},
             "faults": [{"channel": "actuator", "start_s": 1.0, "end_s": 2.0, "magnitude": 0.3}]}
    first = load_scenario("paper", **short)
    second = load_scenario("paper", **short, seed=4,
                           plant={"perturb": {"scale": {"spring_stiffness": 0.95}}})
    sweep_worker.run_cached(first)
    cached = sweep_worker.run_cached(second).summary.to_dict()
    fresh = run_scenario(second).summary.to_dict()
    for d in (cached, fresh):
        d.pop("timing")
        d["synthesis"] = {k: v for k, v in d["synthesis"].items() if not k.endswith("_time_s")}
        for e in d["estimators"].values():
            e.pop("cost_per_sample_us")
    assert cached == fresh


# ------------------------------------------------------------------------------ report
def test_quantiles_count_missing_values_and_reasons_group():
    from testbed.sweep.report import pass_rates, quantiles, reason_class

    rows = [{"m": 1.0, "pass": True, "v": 2}, {"m": 3.0, "pass": False, "v": 1},
            {"m": 2.0, "pass": True, "v": 2}, {"m": None, "pass": False, "v": 1}]
    missing, qs = quantiles(rows, "m")
    # linear interpolation over [1, 2, 3]: q = 1 + 2 p
    assert missing == 1 and qs == pytest.approx([1.0, 1.1, 2.0, 2.9, 3.0])
    assert pass_rates(rows, "v") == [(1, 2, 0), (2, 2, 2)]
    a = reason_class("fa onset at 15 s: settled in 0.624 s (bound 0.3 s)")
    b = reason_class("fa onset at 15 s: settled in 1.13 s (bound 0.3 s)")
    assert a == b == "fa onset at 15 s: settled in ... s (bound 0.3 s)"
    assert reason_class("fs: error after settling 0.0157 (bound 0.002)") == \
        "fs: error after settling ... (bound 0.002)"
