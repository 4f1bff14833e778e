"""What ``testbed --help`` and ``testbed list`` import: none of the heavy libraries.

A behaviour test, not a timing test: in a fresh interpreter, after the command has run,
none of the libraries only other commands need is in ``sys.modules`` (cvxpy and its atom
set, Rerun, pyarrow, matplotlib, Dask, Ray, Optuna; for ``--help`` also numpy, scipy,
MuJoCo and pydantic: a parser needs none of them; for ``list`` also scipy and MuJoCo).
"""

import json
import subprocess
import sys

import pytest

#: Imported by no command that only parses its arguments or lists the scenarios.
HEAVY = ("cvxpy", "rerun", "pyarrow", "matplotlib", "dask", "distributed", "ray", "optuna")
#: Not needed to build the parser either.
NUMERIC = ("numpy", "scipy", "mujoco", "pydantic")

PROBE = """
import contextlib, io, json, sys
import testbed.cli
out = io.StringIO()
with contextlib.redirect_stdout(out):
    try:
        code = testbed.cli.main(sys.argv[1:])
    except SystemExit as exc:
        code = exc.code
print(json.dumps({"code": code, "printed": len(out.getvalue()),
                  "modules": sorted({m.split(".")[0] for m in sys.modules})}))
"""


def _imported(*argv: str) -> dict:
    done = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True,
                          text=True, check=True)
    return json.loads(done.stdout.splitlines()[-1])


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"], ["sweep", "--help"],
                                  ["synth", "--help"], ["certify", "--help"]],
                         ids=" ".join)
def test_help_imports_no_heavy_library(argv):
    got = _imported(*argv)
    assert got["code"] == 0 and got["printed"] > 0
    assert not set(got["modules"]) & {*HEAVY, *NUMERIC}


def test_list_imports_no_heavy_library():
    got = _imported("list")
    assert got["code"] == 0 and got["printed"] > 0  # one line per scenario
    # numpy is allowed: the schema's check that a bounded run has a steady sample uses it
    assert not set(got["modules"]) & {*HEAVY, "scipy", "mujoco"}


@pytest.mark.parametrize(("given", "expected"), [(None, "1"), ("2", "2")])
def test_the_cli_runs_openblas_on_one_thread_unless_told_otherwise(given, expected):
    """Small matrices: BLAS threads only add latency (set before numpy loads OpenBLAS)."""
    import os

    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if given is not None:
        env["OPENBLAS_NUM_THREADS"] = given
    probe = ("import os, testbed.cli, numpy; "
             "print(os.environ['OPENBLAS_NUM_THREADS'])")
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          check=True, env=env)
    assert done.stdout.split() == [expected]


def test_a_second_run_needs_neither_scipy_nor_cvxpy_nor_glfw(tmp_path):
    """``testbed run`` with its EKF and Kalman filter: the first run solves its LMIs and
    scipy's expm and DARE (cvxpy, scipy imported) and caches them; the second reads them
    back and imports neither; neither run imports GLFW (MUJOCO_GL=disable: nothing is
    rendered)."""
    import os

    path = tmp_path / "short.toml"
    path.write_text('name = "short"\nhorizon_s = 1.0\nbaselines = ["ekf", "kalman"]\n')
    env = {**os.environ, "TESTBED_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("TESTBED_NO_CACHE", None)
    env.pop("MUJOCO_GL", None)
    runs = []
    for i in range(2):
        argv = ["run", str(path), "--quiet", "--no-rrd", "--out", str(tmp_path / f"out{i}")]
        done = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True,
                              text=True, check=True, env=env)
        runs.append(json.loads(done.stdout.splitlines()[-1]))
    assert [r["code"] for r in runs] == [0, 0]
    assert {"cvxpy", "scipy"} <= set(runs[0]["modules"])
    assert not set(runs[1]["modules"]) & {"cvxpy", "scipy", "glfw"}
    assert "glfw" not in runs[0]["modules"]
