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
                  "modules": sorted({m.split(".")[0] for m in sys.modules}),
                  "project": sorted(m for m in sys.modules
                                    if m.split(".")[0] in ("observer", "testbed"))}))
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


#: What a run whose design and certificate come from the cache, without ``[control]`` or
#: ``[detection]``, does not use (imported on first use or by the sections that need them).
LAZY_ON_A_HIT = (
    # the LMI families other than the certificate's (decay, meanvalue), their drivers
    *(f"observer.lmi.{m}" for m in ("paper", "l2", "lipschitz", "noise", "robust",
                                    "separation", "separation_solve", "kalman_gains",
                                    "channel_bounds", "drivers", "sdp", "lift")),
    # the synthesis' build, solve-output and verify stages and the diagnosis
    "observer.synthesis_build", "observer.synthesis_verify", "observer.certificate",
    "observer.solver_output", "observer.diagnosis", "observer.assumptions", "observer.bias",
    # the closed loop, the alarms, the estimator contract's check
    "testbed.control.closed_loop", "testbed.control.feedback", "testbed.control.law",
    "testbed.control.metrics", "testbed.control.specs", "testbed.diagnosis",
    "testbed.estimators.conformance",
)
#: The report writer's modules (``testbed report``); the recording uses only its sections.
REPORT_WRITER = ("testbed.report.claims", "testbed.report.markdown", "testbed.report.runs",
                 "testbed.report.canvas", "testbed.report.figures")


@pytest.fixture(scope="module")
def cached_runs(tmp_path_factory) -> list[dict]:
    """A short run with the default scenario's sections (baselines, no ``[control]``, no
    ``[detection]``) three times on one empty cache: solving and storing (no recording),
    then from the cache without and with the Rerun recording; what each imported."""
    import os

    tmp_path = tmp_path_factory.mktemp("cached_runs")
    path = tmp_path / "short.toml"
    path.write_text('name = "short"\nhorizon_s = 1.0\nbaselines = ["ekf", "kalman"]\n')
    env = {**os.environ, "TESTBED_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("TESTBED_NO_CACHE", None)
    env.pop("MUJOCO_GL", None)
    runs = []
    for i, rrd in enumerate((["--no-rrd"], ["--no-rrd"], [])):
        argv = ["run", str(path), "--quiet", *rrd, "--out", str(tmp_path / f"out{i}")]
        done = subprocess.run([sys.executable, "-c", PROBE, *argv], capture_output=True,
                              text=True, check=True, env=env)
        runs.append(json.loads(done.stdout.splitlines()[-1]))
    assert [r["code"] for r in runs] == [0, 0, 0]
    return runs


def test_a_second_run_needs_neither_scipy_nor_cvxpy_nor_glfw(cached_runs):
    """``testbed run`` with its EKF and Kalman filter: the first run solves its LMIs and
    scipy's expm and DARE (cvxpy, scipy imported) and caches them; the second reads them
    back and imports neither; neither run imports GLFW (MUJOCO_GL=disable: nothing is
    rendered)."""
    runs = cached_runs
    assert {"cvxpy", "scipy"} <= set(runs[0]["modules"])
    assert not set(runs[1]["modules"]) & {"cvxpy", "scipy", "glfw"}
    assert "glfw" not in runs[0]["modules"]


def test_a_second_run_imports_no_lmi_family_stage_or_section_it_does_not_use(cached_runs):
    """From the cache, a run without ``[control]`` and ``[detection]`` imports none of
    :data:`LAZY_ON_A_HIT` (the first run, which solves, imports the synthesis stages: the
    names are real modules), and its recording none of the report writer's modules."""
    import importlib.util

    assert all(importlib.util.find_spec(m) is not None for m in (*LAZY_ON_A_HIT,
                                                                 *REPORT_WRITER))
    first, hit, recorded = (set(r["project"]) for r in cached_runs)
    assert {"observer.synthesis_build", "observer.synthesis_verify",
            "observer.lmi.drivers"} <= first
    assert not hit & set(LAZY_ON_A_HIT)
    assert not recorded & {*LAZY_ON_A_HIT, *REPORT_WRITER}
    assert "testbed.report.sections" in recorded  # the recording's summary tab
