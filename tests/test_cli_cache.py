"""The commands' use of the synthesis cache (issue 16): a second ``testbed run`` of a
scenario solves no LMI and writes the same run; ``--no-cache`` solves again and writes no
entry.  Each test has its own cache directory (never the user's)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_cli import short_scenario

import observer.synthesis_build as synthesis_build
from testbed.cli import main

WALL = ("time_s", "cost_per_sample_us", "wall", "timing")


@pytest.fixture
def cache_dir(tmp_path, monkeypatch):
    path = tmp_path / "cache"
    monkeypatch.setenv("TESTBED_CACHE_DIR", str(path))
    monkeypatch.delenv("TESTBED_NO_CACHE", raising=False)
    return path


@pytest.fixture
def problems(monkeypatch):
    """Every LMI problem built (a synthesis or a certificate) is counted: both import
    ``build_problem`` from its module when they build."""
    built = []
    build = synthesis_build.build_problem

    def counted(*args, **kwargs):
        built.append(args[0].name)
        return build(*args, **kwargs)

    monkeypatch.setattr(synthesis_build, "build_problem", counted)
    return built


def strip(obj):
    """A summary without its wall-clock fields."""
    if isinstance(obj, dict):
        return {k: strip(v) for k, v in obj.items() if not any(w in k for w in WALL)}
    if isinstance(obj, list):
        return [strip(v) for v in obj]
    return obj


def same_run(a: Path, b: Path) -> None:
    sa, sb = (strip(json.loads((d / "summary.json").read_text())) for d in (a, b))
    sa.pop("out", None), sb.pop("out", None)
    assert sa == sb
    with np.load(a / "record.npz") as ra, np.load(b / "record.npz") as rb:
        assert ra.files == rb.files
        assert all(np.array_equal(ra[k], rb[k], equal_nan=ra[k].dtype.kind == "f")
                   for k in ra.files)


def entries(cache_dir: Path) -> list[Path]:
    return sorted(cache_dir.rglob("*.npz")) if cache_dir.exists() else []


def test_second_run_solves_no_lmi(tmp_path, cache_dir, problems):
    path = short_scenario(tmp_path)
    args = ["run", str(path), "--quiet", "--no-rrd", "--out"]
    assert main([*args, str(tmp_path / "first")]) == 0
    assert problems, "the first run solves its design"
    stored = entries(cache_dir)
    assert {p.parent.name for p in stored} == {"synthesis", "certificate"}
    problems.clear()
    assert main([*args, str(tmp_path / "second")]) == 0
    assert problems == []
    assert entries(cache_dir) == stored
    same_run(tmp_path / "first", tmp_path / "second")


def test_no_cache_solves_again_and_writes_nothing(tmp_path, cache_dir, problems):
    path = short_scenario(tmp_path)
    args = ["run", str(path), "--quiet", "--no-rrd", "--out"]
    assert main([*args, str(tmp_path / "first"), "--no-cache"]) == 0
    assert problems and entries(cache_dir) == []
    assert main([*args, str(tmp_path / "second")]) == 0
    n = len(problems)
    assert main([*args, str(tmp_path / "third"), "--no-cache"]) == 0
    assert len(problems) > n  # solved although the entries exist
    same_run(tmp_path / "first", tmp_path / "third")


@pytest.mark.parametrize("command", [["synth"], ["certify"]])
def test_synth_and_certify_read_the_cache(tmp_path, cache_dir, problems, capsys, command):
    path = short_scenario(tmp_path)
    assert main([*command, str(path)]) == 0
    first = json.loads(capsys.readouterr().out)
    assert problems
    problems.clear()
    assert main([*command, str(path)]) == 0
    assert problems == []
    assert strip(json.loads(capsys.readouterr().out)) == strip(first)
    assert main([*command, str(path), "--no-cache"]) == 0
    assert problems


def test_a_cached_run_imports_no_cvxpy(tmp_path, cache_dir):
    """The second run's process never imports cvxpy (nor its scipy.stats)."""
    path = short_scenario(tmp_path)
    assert main(["run", str(path), "--quiet", "--no-rrd", "--out", str(tmp_path / "a")]) == 0
    code = ("import sys; from testbed.cli import main; "
            f"rc = main(['run', {str(path)!r}, '--quiet', '--no-rrd', '--out', "
            f"{str(tmp_path / 'b')!r}]); "
            "print(rc, sorted(m for m in ('cvxpy', 'scipy.stats') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip().splitlines()[-1] == "0 []"
