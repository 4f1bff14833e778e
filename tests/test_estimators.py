"""testbed.estimators: the estimator contract (base), the registry, the scenario's estimators.

* every shipped estimator's numpy ``run`` equals its ``reset`` + ``step`` loop, bit for
  bit, with dropped samples (the compiled ``run`` to rounding);
* specs resolve by name, ``module:Class``, ``file.py:Class`` (relative to the scenario) and
  entry point; a bad spec or setting is bad input naming the file and field;
* the noise settings reach the filters' ``Q`` and ``R``.
"""

import textwrap
from pathlib import Path

import numpy as np
import pytest
from conftest_helpers import REFERENCE, ROUNDING_RTOL, assert_rounding_close, ekf_rounding_rtol

from testbed.errors import EXIT_BAD_INPUT, EXIT_FAIL, exit_code
from testbed.estimators.base import EstimatorBase, EstimatorContext, EstimatorError, Tunable
from testbed.estimators.compiled import compiled_enabled, numpy_loops
from testbed.estimators.ekf import EKF
from testbed.estimators.kalman import Kalman
from testbed.estimators.registry import SHIPPED, make, resolve, run_estimator, setting_names
from testbed.estimators.ts import TSObserver, design_gains
from testbed.robot.parameters import RobotParameters
from testbed.robot.ts_model import robot_ts_model
from testbed.scenario import load_scenario, scenario_from_data

PARAMS = RobotParameters(**REFERENCE)
T = 0.012
OUTPUTS = ("motor_angle", "link_angle", "motor_velocity")


def _context(initial=None) -> EstimatorContext:
    model = robot_ts_model(PARAMS, T, outputs=OUTPUTS, sensor_fault_output="link_angle")
    return EstimatorContext(sample_time=T, params=PARAMS, model=model, outputs=OUTPUTS,
                            sensor_fault_output="link_angle", fault_names=("fa", "fs"),
                            noise_std=np.array([1e-4, 1e-4, 1e-3]),
                            quantisation=np.zeros(3),
                            initial_estimate=np.zeros(6) if initial is None else initial)


def _record(n=400, seed=0):
    """Outputs of a slowly excited robot (the EKF's RK4), with a fault and drops."""
    from testbed.estimators.ekf import rk4_step

    rng = np.random.default_rng(seed)
    t = np.arange(n) * T
    u = (0.5 * np.sin(0.7 * t))[:, None]
    x, y = np.zeros(4), np.empty((n, 3))
    for k in range(n):
        fa = 0.2 if t[k] > 1.0 else 0.0
        y[k] = [x[0], x[1] + (0.03 if t[k] > 2.0 else 0.0), x[2]]
        x, _ = rk4_step(PARAMS, x, u[k, 0], fa, T)
    y += rng.standard_normal(y.shape) * [1e-4, 1e-4, 1e-3]
    y[rng.random(n) < 0.1] = np.nan  # whole samples dropped
    y[rng.random(n) < 0.05, 2] = np.nan  # and single channels
    return u, y


@pytest.fixture(scope="module")
def ts_gains():
    from observer import augmented_model

    result = design_gains(augmented_model(_context().model), method="decay", beta=0.9)
    assert result.feasible
    return result.gains


def _loop(est, u, y):
    out = np.empty((y.shape[0], 6))
    x = est.reset()
    for k in range(y.shape[0]):
        out[k] = x
        x = est.step(u[k], y[k])
    return out


@pytest.mark.parametrize("loop", ["numpy", pytest.param("compiled", marks=pytest.mark.skipif(
    not compiled_enabled(), reason="the compiled loops are not built or switched off"))])
@pytest.mark.parametrize("name", ["ekf", "kalman", "ts"])
def test_run_equals_the_reset_step_loop(name, loop, ts_gains):
    """The numpy loop of run() is step() bit for bit; the compiled one equals it to
    rounding (tests/test_compiled_loops.py: its bound)."""
    u, y = _record()
    initial = np.array([0.01, -0.02, 0.0, 0.1, 0.05, 0.0])
    settings = {"gains": ts_gains} if name == "ts" else {}
    if loop == "numpy":
        with numpy_loops():
            est = make(name, _context(initial), settings)
    else:
        est = make(name, _context(initial), settings)
    assert est.loop == loop
    fast = est.run(u, y)
    slow = _loop(est, u, y)
    if loop == "numpy":
        np.testing.assert_array_equal(fast, slow)
    else:  # the EKF rounds as much as numpy's own two forms of it differ (P0 / R ~ 1e8)
        rtol = ekf_rounding_rtol(est, u, y) if name == "ekf" else ROUNDING_RTOL
        assert_rounding_close(fast, slow, rtol=rtol)
    assert fast.shape == (y.shape[0], 6) and np.isfinite(fast).all()
    np.testing.assert_array_equal(fast[0], initial)
    # run() again after the loop: no state leaks from one run to the next
    np.testing.assert_array_equal(est.run(u, y), fast)


def test_shipped_names_and_protocol():
    assert set(SHIPPED) >= {"ts", "ekf", "kalman"}
    assert SHIPPED["ekf"] is EKF and SHIPPED["kalman"] is Kalman and SHIPPED["ts"] is TSObserver
    for cls in (EKF, Kalman):
        names, anything = setting_names(cls)
        assert not anything
        assert set(cls.tunables) <= set(names)
        assert {"motor_torque_std", "link_torque_std", "fa_walk_std", "fs_walk_std",
                "measurement_floor_std", "initial_std"} <= set(names)
        assert all(isinstance(v, Tunable) for v in cls.tunables.values())


def test_noise_settings_reach_q_and_r():
    base = make("kalman_rule", _context())  # the rule by name (the defaults are tuned)
    other = make("kalman_rule", _context(), {"fa_walk_std": 0.06, "link_torque_std": 2e-3,
                                             "measurement_floor_std": 1e-4})
    assert other.filter.Q[4, 4] == pytest.approx(0.06**2)
    assert base.filter.Q[4, 4] == pytest.approx(1e-2**2)
    assert not np.allclose(other.filter.Q[:4, :4], base.filter.Q[:4, :4])
    np.testing.assert_allclose(np.diag(other.filter.R) - np.diag(base.filter.R),
                               1e-4**2 - 1e-5**2, rtol=1e-9)
    ekf = make("ekf", _context(), {"initial_std": [1, 1, 1, 1, 2, 3]})
    np.testing.assert_array_equal(np.diag(ekf.P_initial), [1, 1, 1, 1, 4, 9])


def test_bad_settings_are_bad_input():
    with pytest.raises(EstimatorError, match=r"estimator_settings\.ekf\.fa_walk: unknown"):
        make("ekf", _context(), {"fa_walk": 0.1})
    with pytest.raises(EstimatorError, match=r"estimator_settings\.kalman: .*fa_walk_std"):
        make("kalman", _context(), {"fa_walk_std": -1.0})
    with pytest.raises(EstimatorError, match="unknown estimator"):
        resolve("ukf")
    assert exit_code(EstimatorError("x")) == EXIT_BAD_INPUT


USER = textwrap.dedent('''
    import numpy as np
    from testbed.estimators.base import EstimatorBase, Tunable

    class Hold(EstimatorBase):
        """Holds the initial estimate (a trivial estimator)."""
        name = "hold"
        tunables = {"gain": Tunable(0.0, 1.0)}

        def __init__(self, context, *, gain=0.5):
            super().__init__(context)
            self.gain = gain

        def reset(self):
            return np.array(self.context.initial_estimate, dtype=float)

        def step(self, u_k, y_k):
            return np.array(self.context.initial_estimate, dtype=float)

    NOT_A_CLASS = 3
''')


def test_file_spec_is_relative_to_the_scenario(tmp_path):
    (tmp_path / "hold.py").write_text(USER)
    cls = resolve("hold.py:Hold", relative_to=tmp_path / "scenario.toml")
    assert issubclass(cls, EstimatorBase) and cls.name == "hold"
    est = make("hold.py:Hold", _context(), {"gain": 0.1}, relative_to=tmp_path)
    u, y = _record(50)
    trace = run_estimator(est, u, y, _context())
    assert trace.name == "hold" and trace.z_est.shape == (50, 6)
    with pytest.raises(EstimatorError, match="no such file"):
        resolve("nothere.py:Hold", relative_to=tmp_path)
    with pytest.raises(EstimatorError, match="not an estimator class"):
        resolve("hold.py:NOT_A_CLASS", relative_to=tmp_path)
    with pytest.raises(EstimatorError, match="has no 'Missing'"):
        resolve("hold.py:Missing", relative_to=tmp_path)


def test_module_and_entry_point_specs(tmp_path, monkeypatch):
    (tmp_path / "my_estimators.py").write_text(USER)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert resolve("my_estimators:Hold").name == "hold"
    with pytest.raises(EstimatorError, match="cannot import module 'no_such_mod'"):
        resolve("no_such_mod:Hold")

    import importlib.metadata

    class _EP:
        name, value = "holder", "my_estimators:Hold"

        def load(self):
            import my_estimators
            return my_estimators.Hold

    real = importlib.metadata.entry_points

    def entry_points(**kw):
        return [_EP()] if kw.get("group") == "testbed.estimators" else real(**kw)

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    assert resolve("holder").name == "hold"


def _scenario_data(**fields):
    return {"name": "est_test", "horizon_s": 2.0, **fields}


def test_scenario_baselines_are_checked_when_built(tmp_path):
    from testbed.run.build import build

    path = tmp_path / "s.toml"
    (tmp_path / "hold.py").write_text(USER)
    ok = scenario_from_data(_scenario_data(baselines=["ekf", "hold.py:Hold"],
                                           estimator_settings={"hold": {"gain": 0.2}},
                                           bounds={"judge": "hold"}), path)
    built = build(ok)
    assert [s.name for s in built.estimators] == ["ekf", "hold"]
    cases = [
        ({"baselines": ["ukf"]}, r"s\.toml: baselines\[0\]: ukf: unknown estimator"),
        ({"baselines": ["ekf", "gone.py:X"]}, r"s\.toml: baselines\[1\]: .*no such file"),
        ({"baselines": ["ekf"], "estimator_settings": {"ekf": {"walk": 1}}},
         r"s\.toml: estimator_settings\.ekf\.walk: unknown setting"),
        ({"baselines": ["ekf"], "estimator_settings": {"kalman": {}}},
         r"s\.toml: estimator_settings\.kalman: not among the baselines"),
        ({"baselines": ["hold.py:Hold"], "bounds": {"judge": "other"}},
         r"s\.toml: bounds\.judge: 'other' is not among"),
    ]
    for fields, message in cases:
        scenario = scenario_from_data(_scenario_data(**fields), path)
        with pytest.raises(EstimatorError, match=message):
            build(scenario)


def test_cli_exit_2_on_an_unknown_baseline(tmp_path, capsys):
    from testbed.cli import main

    path = tmp_path / "s.toml"
    path.write_text('name = "x"\nhorizon_s = 2.0\nbaselines = ["ukf"]\n')
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--quiet"]) \
        == EXIT_BAD_INPUT
    err = capsys.readouterr().err
    assert "baselines[0]" in err and str(path) in err
    assert not (tmp_path / "out").exists()


def test_pipeline_runs_every_estimator_through_the_registry(tmp_path):
    from testbed.run.pipeline import run_scenario

    (tmp_path / "hold.py").write_text(USER)
    scenario = scenario_from_data(_scenario_data(baselines=["kalman", "hold.py:Hold"]),
                                  tmp_path / "s.toml")
    result = run_scenario(scenario)
    assert set(result.summary.estimators) == {"ts", "kalman", "hold"}
    assert set(result.record.baselines) == {"kalman", "hold"}
    z, f = result.record.baselines["hold"]
    assert np.all(f == 0.0) and z.shape[1] == 6
    assert exit_code(EstimatorError("x")) != EXIT_FAIL


def test_shipped_scenarios_still_load():
    assert load_scenario("paper").baselines == ["ekf", "kalman"]


# ---- defaults: a tuned settings file when shipped, else the rule; *_rule by name --------
TUNED = '''
[provenance]
tune_file = "tune.toml"
design_set = ["paper"]
budget = "2 trials x 1 scenario"
objective = "slowest settle"
best_trial = 1
date = "2025-01-01"

[settings]
fa_walk_std = 0.06
fs_walk_std = 0.01
'''


def test_tuned_file_gives_the_defaults_and_the_rule_stays_by_name(tmp_path, monkeypatch):
    import testbed.estimators.presets as presets

    monkeypatch.setattr(presets, "TUNED_DIR", tmp_path)
    rule = make("ekf", _context())
    assert rule.settings_source == "rule" and rule.noise.fa_walk_std == 1e-2
    (tmp_path / "ekf.toml").write_text(TUNED)
    tuned = make("ekf", _context())
    assert tuned.noise.fa_walk_std == 0.06 and tuned.noise.fs_walk_std == 0.01
    assert tuned.noise.motor_torque_std == 1e-3  # not in the file: the rule's
    assert tuned.settings_source == str(tmp_path / "ekf.toml")
    assert tuned.filter.Q[4, 4] == pytest.approx(0.06**2)
    # the scenario's settings override the file's, key by key
    given = make("ekf", _context(), {"fa_walk_std": 0.02})
    assert given.noise.fa_walk_std == 0.02 and given.noise.fs_walk_std == 0.01
    assert given.settings_source.endswith(" + given")
    # the rule by name ignores the file; kalman has no file here: the rule
    assert make("ekf_rule", _context()).noise.fa_walk_std == 1e-2
    assert make("kalman", _context()).settings_source == "rule"
    assert make("kalman_rule", _context()).name == "kalman_rule"


@pytest.mark.parametrize(("text", "message"), [
    ("[settings]\nfa_walk_std = 0.1\n", "provenance: a tuned settings file needs"),
    (TUNED.replace('best_trial = 1\n', ''), r"provenance\.best_trial: missing"),
    (TUNED + "walk = 1\n", r"settings\.walk: unknown setting of ekf"),
    (TUNED + "[extra]\n", "extra: unknown table"),
    ("not toml [", "not a readable TOML file"),
])
def test_a_bad_tuned_file_is_named(tmp_path, monkeypatch, text, message):
    import testbed.estimators.presets as presets

    monkeypatch.setattr(presets, "TUNED_DIR", tmp_path)
    (tmp_path / "ekf.toml").write_text(text)
    with pytest.raises(EstimatorError, match=message) as info:
        make("ekf", _context())
    assert "ekf.toml" in str(info.value)


def test_the_summary_records_each_filter_s_settings():
    from testbed.run.pipeline import run_scenario

    scenario = load_scenario("paper", horizon_s=2.0, faults=[], bounds={"fault_error": {},
                             "state_error": {}}, baselines=["ekf", "kalman_rule"],
                             estimator_settings={"ekf": {"fa_walk_std": 0.05}})
    est = run_scenario(scenario).summary.estimators
    assert est["ekf"].settings["fa_walk_std"] == 0.05
    assert est["ekf"].settings_source.endswith(" + given")
    assert est["kalman_rule"].settings_source == "rule"
    assert est["ts"].settings is None


def test_a_shipped_tuned_file_is_named_relative_to_the_package(tmp_path, monkeypatch):
    """The same run names the same source in every checkout and from every directory; a
    user's own file stays as given."""
    from testbed.estimators.presets import PACKAGE_DIR, source_name

    monkeypatch.chdir(tmp_path)
    assert make("ekf", _context()).settings_source == "testbed/estimators/tuned/ekf.toml"
    assert source_name(PACKAGE_DIR / "estimators" / "tuned" / "kalman.toml") == \
        "testbed/estimators/tuned/kalman.toml"
    assert source_name(Path("mine/ekf.toml")) == "mine/ekf.toml"
    assert source_name(tmp_path / "ekf.toml") == str(tmp_path / "ekf.toml")
