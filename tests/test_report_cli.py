"""`testbed report` on bad inputs: exit 2, one stderr line naming file and field, nothing written.

Every case starts from two valid run directories, breaks one thing, and checks that the
command refuses it before creating ``--out`` and leaves every input byte unchanged.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from conftest_helpers import REPO, make_record, slim
from summary_factory import make_run_summary, with_channels, write_typed_run_dir

from testbed.cli import main


def _summary_edit(edit: Callable[[dict], object]) -> Callable[[Path], str]:
    """Change the parsed summary.json of the run; the message must name summary.json."""
    def apply(run: Path) -> str:
        path = run / "summary.json"
        data = json.loads(path.read_text())
        replaced = edit(data)
        path.write_text(json.dumps(data if replaced is None else replaced))
        return str(path)

    return apply


def _summary_text(text: str) -> Callable[[Path], str]:
    def apply(run: Path) -> str:
        (run / "summary.json").write_text(text)
        return str(run / "summary.json")

    return apply


def _record_edit(edit: Callable[[dict, dict], None]) -> Callable[[Path], str]:
    """Change the arrays or labels of the run's record.npz."""
    def apply(run: Path) -> str:
        path = run / "record.npz"
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files if k != "labels"}
            labels = json.loads(str(data["labels"]))
        edit(arrays, labels)
        np.savez_compressed(path, **arrays, labels=json.dumps(labels))
        return str(path)

    return apply


def _remove(name: str) -> Callable[[Path], str]:
    def apply(run: Path) -> str:
        (run / name).unlink()
        return str(run)

    return apply


def _record_bytes(content: bytes) -> Callable[[Path], str]:
    def apply(run: Path) -> str:
        (run / "record.npz").write_bytes(content)
        return str(run / "record.npz")

    return apply


def _pop(key):
    def edit(d):
        del d[key]

    return edit


def _drop_array(name):
    def edit(arrays, labels):
        del arrays[name]

    return edit


def _set(*path_and_value):
    *path, value = path_and_value

    def edit(d):
        for key in path[:-1]:
            d = d[key]
        d[path[-1]] = value

    return edit


CASES = {
    # summary.json: not a summary at all
    "summary {}": (_summary_text("{}"), "scenario: missing"),
    "summary []": (_summary_text("[]"), "expected a JSON object"),
    "summary empty": (_summary_text(""), "not valid JSON"),
    "summary truncated": (_summary_text('{"scenario": "x", '), "not valid JSON"),
    "summary null": (_summary_text("null"), "expected a JSON object, got null"),
    # summary.json: a field missing, of the wrong type, or unknown
    "no pass": (_summary_edit(_pop("pass")), "pass: missing"),
    "no faults": (_summary_edit(_pop("faults")), "faults: missing"),
    "no timing": (_summary_edit(_pop("timing")), "timing: missing"),
    "pass a string": (_summary_edit(_set("pass", "yes")), "pass: expected true or false"),
    "seed a float": (_summary_edit(_set("seed", 1.5)), "seed: expected an integer"),
    "faults an object": (_summary_edit(_set("faults", {})), "faults: expected a list"),
    "event unknown": (_summary_edit(_set("faults", 0, "event", "start")),
                      "faults[0].event: expected one of"),
    "settle time text": (_summary_edit(_set("faults", 1, "settle_time_s", "0.2")),
                         "faults[1].settle_time_s: expected a number or null"),
    "band missing": (_summary_edit(lambda d: _pop("band")(d["faults"][0])),
                     "faults[0].band: missing"),
    "signal rmse text": (_summary_edit(_set("signals", "fa", "rmse", "small")),
                         "signals.fa.rmse: expected a number"),
    "synthesis null": (_summary_edit(_set("synthesis", None)), "synthesis: expected a JSON"),
    "gains ragged": (_summary_edit(_set("synthesis", "gains", [[1.0]])),
                     "synthesis.gains[0][0]: expected a list"),
    "beta a bool": (_summary_edit(_set("synthesis", "beta", True)),
                    "synthesis.beta: expected a number"),
    "unknown key": (_summary_edit(_set("surprise", 1)), "surprise: unknown field"),
    "timing a list": (_summary_edit(_set("timing", [1, 2, 3])), "timing: expected a JSON"),
    # record.npz
    "record lacks f_est": (_record_edit(_drop_array("f_est")), "lacks the array 'f_est'"),
    "record lacks t": (_record_edit(_drop_array("t")), "lacks the array 't'"),
    "record short z_est": (_record_edit(lambda a, lab: a.update(z_est=a["z_est"][:-3])),
                           "z_est: expected shape"),
    "record text array": (_record_edit(lambda a, lab: a.update(u=a["u"].astype(str))),
                          "u: expected a numeric array"),
    "record labels window": (_record_edit(lambda a, lab: lab["windows"][0].update(end_s="x")),
                             "labels: windows[0].end_s: expected a number"),
    # record.npz: an array it does not hold (refused like an unknown summary field)
    "record extra string": (_record_edit(lambda a, lab: a.update(notes=np.array("hi"))),
                            "notes: unknown array"),
    "record extra object": (_record_edit(lambda a, lab: a.update(
        blob=np.array([{"k": 1}], dtype=object))), "blob: unknown array"),
    "record extra numbers": (_record_edit(lambda a, lab: a.update(extra=np.zeros(3))),
                             "extra: unknown array"),
    "record not npz": (_record_bytes(b"hello"), "not a readable record.npz"),
    "record empty": (_record_bytes(b""), "not a readable record.npz"),
    # the directory itself
    "no summary.json": (_remove("summary.json"), "not a run directory (no summary.json)"),
    "no record.npz": (_remove("record.npz"), "not a run directory (no record.npz)"),
}


def _tree_digest(root: Path) -> dict[str, str]:
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def template(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("template")
    record = with_channels(slim(make_record(60)))
    write_typed_run_dir(root / "good", record, make_run_summary(record))
    write_typed_run_dir(root / "bad", record, make_run_summary(record))
    return root


@pytest.fixture
def two_runs(tmp_path, template) -> tuple[Path, Path]:
    import shutil

    shutil.copytree(template, tmp_path / "runs")
    return tmp_path / "runs" / "good", tmp_path / "runs" / "bad"


def _refused(capsys, argv: list[str], out: Path, inputs: Path, named: str, field: str):
    before = _tree_digest(inputs)
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and named in lines[0] and field in lines[0], lines[0]
    assert not out.exists(), "report wrote its folder although an input was bad"
    assert _tree_digest(inputs) == before


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_bad_run_is_refused_before_anything_is_written(tmp_path, capsys, two_runs, case):
    good, bad = two_runs
    corrupt, field = CASES[case]
    named = corrupt(bad)
    out = tmp_path / "report"
    # the bad run second: the first, valid one must not have been drawn already
    _refused(capsys, ["report", str(good), str(bad), "--out", str(out)], out, good.parent,
             named, field)


def test_missing_run_directory(tmp_path, capsys, two_runs):
    good, _ = two_runs
    out = tmp_path / "report"
    absent = tmp_path / "nowhere"
    _refused(capsys, ["report", str(good), str(absent), "--out", str(out)], out, good.parent,
             str(absent), "no such run directory")


def test_out_is_a_file(tmp_path, capsys, two_runs):
    good, _ = two_runs
    out = tmp_path / "report.md"
    out.write_text("mine")
    assert main(["report", str(good), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0] and str(out) in err[0]
    assert out.read_text() == "mine"


def test_out_that_cannot_be_created(tmp_path, capsys, two_runs):
    good, _ = two_runs
    blocker = tmp_path / "file"
    blocker.write_text("mine")
    out = blocker / "report"  # a folder inside a file
    assert main(["report", str(good), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(out) in err[0] and "cannot write in" in err[0]
    assert blocker.read_text() == "mine"


def test_out_with_foreign_files_is_refused_and_a_previous_report_is_replaced(
        tmp_path, capsys, two_runs):
    """--out is checked like testbed run's: a user's file stops the report, an earlier
    report (report.md and PNGs) is replaced whole, stale figures included."""
    good, _ = two_runs
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.md").write_text("precious")
    assert main(["report", str(good), "--out", str(mine)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "notes.md" in err[0]
    assert sorted(p.name for p in mine.iterdir()) == ["notes.md"]

    out = tmp_path / "report"
    assert main(["report", str(good), "--out", str(out)]) == 0
    stale = out / "old_figure.png"
    stale.write_bytes(b"\x89PNG\r\n\x1a\n")
    assert main(["report", str(good), "--out", str(out)]) == 0
    assert (out / "report.md").is_file() and not stale.exists()


def test_valid_runs_still_make_a_report(tmp_path, capsys, two_runs):
    good, bad = two_runs
    out = tmp_path / "report"
    assert main(["report", str(good), str(bad), "--out", str(out)]) == 0
    assert (out / "report.md").is_file()
    assert capsys.readouterr().out.strip() == str(out / "report.md")


def test_empty_summary_from_a_real_process(tmp_path, two_runs):
    """The console path too: one line on stderr, exit 2, no folder."""
    good, _ = two_runs
    (good / "summary.json").write_text("{}")
    out = tmp_path / "report"
    proc = subprocess.run([sys.executable, "-m", "testbed", "report", str(good), "--out",
                           str(out)], capture_output=True, text=True, cwd=tmp_path,
                          env={"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin"}, check=False)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"testbed report: error: {good / 'summary.json'}: scenario: missing"]
    assert not out.exists()
