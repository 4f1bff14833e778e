"""A user's estimator (issue 15 part 3): the conformance check, the example, isolation.

* ``testbed.estimators.check`` passes the shipped estimators and the example, and names
  each kind of broken estimator (shape, NaN, information pattern, determinism, run
  different from the loop, a tunable that is no setting);
* ``examples/luenberger_scenario.toml`` runs the example beside the shipped estimators,
  with every metric and sweep columns;
* an estimator that raises, returns the wrong shape or NaN everywhere is isolated: the
  others run, the summary names it, the run fails (CLI exit 1, one line), and the output
  directory is complete.
"""

import json
import re
import textwrap
from typing import ClassVar

import numpy as np
import pytest
from conftest_helpers import REPO

from testbed.errors import EXIT_FAIL
from testbed.estimators import EstimatorBase, Tunable, check

EXAMPLE = REPO / "examples" / "luenberger_scenario.toml"


class _Hold(EstimatorBase):
    """Holds x_{0|-1}: a conforming (useless) estimator to break in subclasses."""

    name = "hold"

    def reset(self):
        self._k = 0
        return np.zeros(self.context.n_state)

    def step(self, u_k, y_k):
        self._k += 1
        return np.zeros(self.context.n_state)


class _UsesCurrentY(_Hold):
    """Reports an estimate of sample k that has seen y_k (a filtered, not predicted one)."""

    def run(self, u, y):
        x = np.zeros((y.shape[0], self.context.n_state))
        x[:, 1] = np.nan_to_num(y[:, 1])
        return x


class _WrongShape(_Hold):
    def run(self, u, y):
        return np.zeros((y.shape[0], 4))


class _NaNs(_Hold):
    def step(self, u_k, y_k):
        return np.full(self.context.n_state, np.nan)


class _Random(_Hold):
    def step(self, u_k, y_k):
        return np.random.default_rng().normal(size=self.context.n_state)


class _FastButDifferent(_Hold):
    def run(self, u, y):
        return np.ones((y.shape[0], self.context.n_state))


class _BadTunable(_Hold):
    tunables: ClassVar[dict] = {"gain": Tunable(0.0, 1.0)}


@pytest.mark.parametrize(("cls", "message"), [
    (_UsesCurrentY, "information pattern: changing y_150 changed the estimate of sample 150"),
    (_WrongShape, r"run returned shape \(300, 4\)"),
    (_NaNs, "run returned NaN or inf"),
    (_Random, "not deterministic"),
    (_FastButDifferent, "differs from the reset \\+ step loop"),
    (_BadTunable, "tunables.gain: not a keyword setting"),
])
def test_check_names_each_kind_of_broken_estimator(cls, message):
    problems = check(cls)
    assert any(re.search(message, p) for p in problems), problems


@pytest.mark.parametrize("spec", ["ekf", "kalman", "ekf_rule", "kalman_rule", "ts",
                                  str(REPO / "examples" / "luenberger.py") + ":Luenberger"])
def test_the_shipped_estimators_and_the_example_conform(spec):
    assert check(spec) == []
    assert check(_Hold) == []


def test_check_reports_an_unknown_spec_as_a_problem():
    (problem,) = check("no_such_estimator")
    assert "unknown estimator" in problem


def _short_example(tmp_path, baselines=None, **extra):
    """The example scenario, 8 s with one fault, from a copy beside the example file."""
    from testbed.scenario import read_scenario_data, scenario_from_data

    data = read_scenario_data(EXAMPLE)
    data.update(horizon_s=8.0, faults=[{"channel": "actuator", "start_s": 2.0, "end_s": 5.0,
                                         "magnitude": 0.3}], **extra)
    data["bounds"] = {**data["bounds"], "steady_after_s": 1.0}
    if baselines is not None:
        data["baselines"] = baselines
        data["estimator_settings"] = {}
    return scenario_from_data(data, EXAMPLE.parent / "luenberger_scenario.toml")


def test_the_example_scenario_runs_the_user_estimator_beside_the_shipped_ones(tmp_path):
    from testbed.run.pipeline import run_scenario
    from testbed.sweep.table import summary_row

    result = run_scenario(_short_example(tmp_path))
    est = result.summary.estimators
    assert list(est) == ["ts", "ekf", "kalman", "luenberger"]
    lu = est["luenberger"]
    assert lu.settings == {"pole_radius": 0.95, "spread": 0.1}
    assert lu.signals["fa"]["max_abs_error_after_settling"] is not None
    assert lu.slowest_settle_s is not None and lu.cost_per_sample_us > 0
    assert set(result.record.baselines) == {"ekf", "kalman", "luenberger"}
    row = summary_row(json.loads(result.summary.to_json()), ("fa",))
    assert any(key.startswith("luenberger.") for key in row), sorted(row)


BROKEN = textwrap.dedent('''
    import numpy as np
    from testbed.estimators import EstimatorBase

    class Raises(EstimatorBase):
        name = "raises"
        def reset(self):
            return np.zeros(self.context.n_state)
        def step(self, u_k, y_k):
            raise RuntimeError("boom")

    class Shape(Raises):
        name = "shape"
        def run(self, u, y):
            return np.zeros((3, 3))

    class AllNaN(Raises):
        name = "allnan"
        def step(self, u_k, y_k):
            return np.full(self.context.n_state, np.nan)
''')


@pytest.mark.parametrize(("spec", "message"), [
    ("broken.py:Raises", "estimator raises raised RuntimeError: boom"),
    ("broken.py:Shape", r"estimator shape: run returned shape \(3, 3\)"),
    ("broken.py:AllNaN", r"estimator allnan: run returned NaN or inf \(first at sample 1\)"),
])
def test_a_broken_estimator_is_isolated(tmp_path, spec, message):
    from testbed.run.pipeline import run_scenario
    from testbed.scenario import load_scenario

    (tmp_path / "broken.py").write_text(BROKEN)
    scenario_file = tmp_path / "s.toml"
    scenario_file.write_text(f'name = "b"\nhorizon_s = 3.0\nbaselines = ["kalman", "{spec}"]\n')
    result = run_scenario(load_scenario(scenario_file))
    name = spec.split(":")[1].lower()
    summary = result.summary
    assert list(summary.estimator_failures) == [name]
    assert re.search(message, summary.estimator_failures[name])
    assert set(summary.estimators) == {"ts", "kalman"}  # the others ran
    assert set(result.record.baselines) == {"kalman"}
    assert not summary.passed and name in summary.failure


def test_cli_exit_1_one_line_and_a_complete_output(tmp_path, capsys):
    from testbed.cli import main

    (tmp_path / "broken.py").write_text(BROKEN)
    scenario_file = tmp_path / "s.toml"
    scenario_file.write_text('name = "b"\nhorizon_s = 3.0\nbaselines = ["broken.py:Raises"]\n')
    out = tmp_path / "out"
    assert main(["run", str(scenario_file), "--out", str(out), "--quiet", "--no-rrd"]) \
        == EXIT_FAIL
    lines = capsys.readouterr().err.strip().splitlines()
    assert lines == ["testbed run: b: estimator raises raised RuntimeError: boom"]
    assert sorted(p.name for p in out.iterdir()) == ["record.npz", "summary.json"]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["estimator_failures"] == {"raises": lines[0].split("b: ", 1)[1]}
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_a_constructor_that_raises_is_bad_input_when_built(tmp_path):
    from testbed.estimators import EstimatorError
    from testbed.run.build import build
    from testbed.scenario import load_scenario

    (tmp_path / "bad.py").write_text(BROKEN + textwrap.dedent('''
        class Refuses(Raises):
            name = "refuses"
            def __init__(self, context, *, level=1):
                super().__init__(context)
                raise RuntimeError(f"level {level} is not supported")
    '''))
    scenario_file = tmp_path / "s.toml"
    scenario_file.write_text('name = "b"\nhorizon_s = 3.0\nbaselines = ["bad.py:Refuses"]\n')
    with pytest.raises(EstimatorError, match=r"s\.toml: baselines\[0\]: refuses "
                       r"cannot be built: RuntimeError: level 1"):
        build(load_scenario(scenario_file))
