"""The command line: exit codes, outputs, and bad input (one line, exit 2, nothing written)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest_helpers import OWN_MODEL, REPO

from testbed.cli import main
from testbed.plant import DEFAULT_MJCF


def short_scenario(tmp_path: Path, extra: str = "", name: str = "short") -> Path:
    """A 6 s scenario with one actuator step (fast enough for the test suite)."""
    path = tmp_path / f"{name}.toml"
    path.write_text(
        f'name = "{name}"\nhorizon_s = 6.0\n[plant]\nmjcf = "{DEFAULT_MJCF}"\n'
        '[[faults]]\nchannel = "actuator"\nstart_s = 2.0\nend_s = 4.0\nmagnitude = 0.3\n'
        + extra
    )
    return path


def test_run_writes_summary_record_and_recording(tmp_path, capsys):
    out = tmp_path / "out"
    rc = main(["run", str(short_scenario(tmp_path)), "--out", str(out), "--quiet"])
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in ("scenario", "pass", "synthesis", "faults", "signals", "sector_ok", "timing"):
        assert key in summary
    assert set(summary["timing"]) >= {"wall_s", "simulate_s", "synthesis_s"}
    onset = [f for f in summary["faults"] if f["event"] == "onset"]
    assert [(f["name"], f["onset_s"], f["magnitude"]) for f in onset] == [("fa", 2.0, 0.3)]
    assert onset[0]["settle_time_s"] <= 0.3
    assert summary["paper_theorem"]["feasible"] is False
    assert (out / "short.rrd").stat().st_size > 0 and (out / "record.npz").is_file()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".out.")], "temp dir left"


def test_a_variant_gets_its_own_default_folder(tmp_path, monkeypatch):
    """``--method``/``--beta`` without ``--out``: runs/<name>-<method>-beta<beta>, so a
    variant never replaces the scenario's own runs/<name> (exit 1 when a variant fails its
    bounds: it is written all the same)."""
    path = short_scenario(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(path), "--quiet", "--no-rrd"]) == 0
    plain = (tmp_path / "runs" / "short" / "summary.json").read_text()
    assert main(["run", str(path), "--quiet", "--no-rrd", "--method", "l2"]) in (0, 1)
    assert main(["run", str(path), "--quiet", "--no-rrd", "--beta", "0.95"]) in (0, 1)
    runs = tmp_path / "runs"
    assert sorted(p.name for p in runs.iterdir()) == ["short", "short-beta0.95", "short-l2"]
    assert json.loads((runs / "short-l2" / "summary.json").read_text())["synthesis"][
        "method"] == "l2"
    assert json.loads((runs / "short-beta0.95" / "summary.json").read_text())["synthesis"][
        "beta"] == 0.95
    assert (runs / "short" / "summary.json").read_text() == plain


def test_run_exit_1_when_a_bound_fails(tmp_path):
    path = short_scenario(tmp_path, "[bounds]\nsettle_time_s = 0.01\n")
    assert main(["run", str(path), "--out", str(tmp_path / "o"), "--quiet", "--no-rrd"]) == 1
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["pass"] is False
    assert any(not f["pass"] for f in summary["faults"])


def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys):
    path = short_scenario(tmp_path, "[observer]\nbeta = 2.0\n")
    out = tmp_path / "never"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "observer.beta" in err and str(path) in err
    assert not out.exists()
    assert main(["run", str(tmp_path / "missing.toml")]) == 2


def test_synth_json_and_the_papers_theorem(tmp_path, capsys):
    path = short_scenario(tmp_path)
    assert main(["synth", str(path)]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["method"] == "decay" and res["feasible"] is True and res["reason"] is None
    assert res["gain_rows"] == ["motor_angle", "link_angle", "motor_velocity",
                                "link_velocity", "fa", "fs"]
    assert res["gain_columns"] == ["motor_angle", "link_angle", "motor_velocity"]
    assert len(res["gains"]) == 2 and len(res["gains"][0]) == 6 and len(res["gains"][0][0]) == 3
    assert res["achieved_decay"] < 0.9
    assert main(["synth", str(path), "--method", "paper"]) == 1
    res = json.loads(capsys.readouterr().out)
    assert res["feasible"] is False and res["beta"] == 0.5
    assert "input u_k" in res["reason"] and "eigenvalue 1" in res["reason"]


def test_list_names_every_scenario(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out.splitlines()
    names = {line.split()[0] for line in out}
    assert {p.stem for p in (REPO / "scenarios").glob("*.toml")} == names


def test_report_without_runs_is_bad_input(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["report"]) == 2
    assert "no run directories" in capsys.readouterr().err


def test_console_script_module_entry(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "testbed", "list"], capture_output=True,
                          text=True, cwd=tmp_path, check=False)
    assert proc.returncode == 0 and "paper" in proc.stdout


def test_existing_out_dir_with_other_files_is_refused_untouched(tmp_path, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("precious")
    rc = main(["run", str(short_scenario(tmp_path)), "--out", str(out), "--quiet"])
    assert rc == 2
    assert "not an earlier output" in capsys.readouterr().err
    assert (out / "notes.txt").read_text() == "precious"
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]


@pytest.mark.parametrize("impostor", [
    "dir.rrd/",                 # a folder named like a recording (it was deleted once)
    "summary.json/",            # a folder named like the summary
    "paper.rrd:not rerun",      # a file named .rrd that is no Rerun recording
    "record.npz:not a zip",     # a file named record.npz that is no archive
    "summary.json:[1, 2]",      # JSON, but not a run summary
])
def test_an_entry_named_like_a_run_file_is_checked_by_type_and_content(tmp_path, capsys,
                                                                        impostor):
    """--out is replaced only when every entry IS an earlier run's file, whatever its name."""
    out = tmp_path / "mine"
    out.mkdir()
    name, _, content = impostor.partition(":")
    if name.endswith("/"):
        (out / name.rstrip("/")).mkdir()
        (out / name.rstrip("/") / "inside.txt").write_text("precious")
    else:
        (out / name).write_text(content)
    before = sorted(str(p.relative_to(out)) for p in out.rglob("*"))
    rc = main(["run", str(short_scenario(tmp_path)), "--out", str(out), "--quiet", "--no-rrd"])
    assert rc == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not an earlier output" in err[0], err
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*")) == before
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left == sorted(["mine", *_scenario_files(tmp_path)])


def _scenario_files(directory):
    return [p.name for p in directory.iterdir() if p.suffix == ".toml"]


def test_an_out_whose_parents_cannot_be_created_leaves_nothing(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    rc = main(["run", str(short_scenario(tmp_path)), "--out", str(blocker / "a" / "b"),
               "--quiet", "--no-rrd"])
    assert rc == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1
    assert blocker.read_text() == "x"


def test_a_previous_run_directory_is_replaced(tmp_path):
    out = tmp_path / "run"
    path = short_scenario(tmp_path)
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-rrd"]) == 0
    first = (out / "summary.json").read_text()
    assert main(["run", str(path), "--out", str(out), "--quiet", "--no-rrd"]) == 0
    assert json.loads((out / "summary.json").read_text())["scenario"] == json.loads(first)[
        "scenario"]


def test_non_finite_field_is_bad_input_before_anything_runs(tmp_path, capsys):
    path = short_scenario(tmp_path, "[plant.initial]\nmotor_angle = nan\n")
    out = tmp_path / "o"
    assert main(["run", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "plant.initial.motor_angle" in err
    assert not out.exists()


def test_malformed_mjcf_is_one_line_naming_the_field(tmp_path, capsys):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></worldbody></mujoco>")
    path = tmp_path / "m.toml"
    path.write_text(f'name = "m"\n[plant]\nmjcf = "{bad}"\n')
    assert main(["run", str(path), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "plant.mjcf" in err
    assert not (tmp_path / "o").exists()


def test_report_refuses_a_directory_that_is_not_a_run(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    out = tmp_path / "rep"
    assert main(["report", str(tmp_path / "empty"), "--out", str(out)]) == 2
    assert "not a run directory" in capsys.readouterr().err
    assert not out.exists()




def test_synth_on_a_users_own_model(tmp_path, capsys):
    path = tmp_path / "own.toml"
    path.write_text(OWN_MODEL)
    assert main(["synth", "--model", str(path), "--beta", "0.9"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["feasible"] and res["achieved_decay"] < 0.9
    assert res["gain_rows"] == ["x1", "x2", "fa", "fs"] and res["assumptions"]["ok"] is True
    assert main(["synth", "--model", str(path), "--method", "paper"]) == 1
    assert json.loads(capsys.readouterr().out)["feasible"] is False
    assert main(["synth", "--model", str(tmp_path / "none.toml")]) == 2
    assert "no such model file" in capsys.readouterr().err


def test_cli_method_choices_are_the_observers():
    from observer.synthesis import METHODS as OBSERVER_METHODS
    from testbed.cli.synth import METHODS as CLI_METHODS

    assert tuple(CLI_METHODS) == tuple(OBSERVER_METHODS)
