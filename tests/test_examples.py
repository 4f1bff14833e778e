"""Every script in ``examples/`` runs as a user would run it, and says the truth.

Each example is run as a subprocess with this tree on ``PYTHONPATH`` (so the code under
test is this checkout, not an installed copy); it must exit 0 with nothing on stderr.
"""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest_helpers import REPO

from observer import load_model

EXAMPLES = REPO / "examples"
SCRIPTS = sorted([*EXAMPLES.glob("*.py"), *EXAMPLES.glob("*.sh")])
# A guard against a hung example, not a timing assertion (each takes a few seconds).
HANG_TIMEOUT_S = 300


def _run(script: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(REPO), "PYTHON": sys.executable}
    command = ["bash", str(script)] if script.suffix == ".sh" else [sys.executable, str(script)]
    return subprocess.run(command, cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=HANG_TIMEOUT_S, check=False)


def _own_model_module():
    spec = importlib.util.spec_from_file_location("own_model", EXAMPLES / "own_model.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_there_are_examples():
    names = {p.name for p in SCRIPTS}
    assert {"own_model.py", "synth_model_file.sh"} <= names


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_example_runs_cleanly(script):
    proc = _run(script)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stderr == ""


def test_own_model_reports_convergence():
    out = _run(EXAMPLES / "own_model.py").stdout
    assert "converged" in out.splitlines()[-1]
    assert "NOT CONVERGED" not in out


def test_own_model_detects_an_estimate_that_has_not_converged(monkeypatch, capsys):
    # Judging from t = 0 includes the initial transient (zero initial estimate, step
    # faults): the check must then fail, which shows it can.
    module = _own_model_module()
    monkeypatch.setattr(module, "SETTLE_S", 0.0)
    assert module.main() == 1
    assert "NOT CONVERGED" in capsys.readouterr().out


def test_the_model_file_is_the_scripts_model():
    # The TOML states the same matrices in decimal: equal to the last bit of a float
    # written with repr (round trip), hence exact equality.
    built = _own_model_module().build_model()
    loaded = load_model(EXAMPLES / "pendulum_model.toml")
    for key, value in built.to_dict().items():
        if key == "sample_time" or key.endswith("_names"):
            assert getattr(loaded, key) == getattr(built, key), key
        else:
            np.testing.assert_array_equal(getattr(loaded, key), value, err_msg=key)


def test_premise_receives_the_augmented_estimate():
    # The weights depend on X1h[0] = theta only, are convex, and equal mu_1 = 1 at
    # theta = 0 (sinc = 1, rule 1) and mu_2 = 1 at theta = pi/2 (sinc = 2/pi, rule 2).
    module = _own_model_module()
    u = np.zeros(1)
    np.testing.assert_allclose(module.premise(np.array([0.0, 5.0, 1.0, -1.0]), u), [1, 0])
    np.testing.assert_allclose(module.premise(np.array([np.pi / 2, 0, 0, 0]), u), [0, 1],
                               atol=1e-15)  # sinc(pi/2) = 2/pi up to rounding
    mu = module.premise(np.array([0.7, 0, 0, 0]), u)
    assert mu.min() >= 0 and mu.sum() == pytest.approx(1.0)
