"""The T-S designs of issue 17 on the robot: ``kalman_gains`` with the filters' noise
settings, the ``ts`` tunables of both methods, and the Pareto points.

The shipped tuned ``kalman_gains`` settings are certified at the returned point (the decay
blocks assembled at ``(P, L = P W)``), their noise settings reach ``Q`` and ``R`` exactly
as the filters', and the tuner suggests a method's weights only in that method's trials.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest

from observer import augmented_model, lmi_blocks
from testbed.estimators.noise_rule import RULE, _measurement_cov, _process_cov
from testbed.run.build import build, design_observer, method_options, sampling_setup
from testbed.scenario import load_scenario
from testbed.tune.space import observer_fields, suggest

REPO = Path(__file__).resolve().parents[1]
TUNED = REPO / "testbed" / "estimators" / "tuned" / "ts_kalman_gains.toml"


def _tuned() -> dict:
    return tomllib.loads(TUNED.read_text())["settings"]


def _scenario(settings: dict):
    data = observer_fields({}, settings)
    return load_scenario("paper", observer=data)


def test_kalman_gains_noise_settings_reach_q_and_r():
    """A setting given is the filters' (same Q, R as the EKF with it); one left out is
    the rule's."""
    given = {"fa_walk_std": 0.02, "link_torque_std": 3e-3, "measurement_floor_std": 1e-4}
    s = _scenario({"method": "kalman_gains", **{f"kalman_gains.{k}": v
                                                for k, v in given.items()}})
    built = build(s)
    aug = augmented_model(built.model)
    options = method_options(s, aug, "kalman_gains", built.params)["options"]
    noise = dataclasses.replace(RULE, **given)
    setup = sampling_setup(s)
    np.testing.assert_array_equal(options["process"], _process_cov(built.params, setup, noise))
    np.testing.assert_array_equal(options["measurement"], _measurement_cov(setup, noise))
    rule = method_options(_scenario({"method": "kalman_gains"}), aug, "kalman_gains",
                          built.params)["options"]
    assert rule["process"][4, 4] == pytest.approx(RULE.fa_walk_std**2)
    assert options["process"][4, 4] == pytest.approx(0.02**2)
    assert options["process"][5, 5] == rule["process"][5, 5]  # fs walk: the rule's


def test_the_shipped_tuned_kalman_gains_are_certified_at_the_returned_point():
    settings = _tuned()
    assert settings["method"] == "kalman_gains"
    s = _scenario(settings)
    built = build(s)
    aug = augmented_model(built.model)
    r = design_observer(s, built.model, aug=aug, params=built.params)
    assert r.feasible, r.reason
    P = r.lyapunov["P"]
    assert np.linalg.eigvalsh(P)[0] >= 1.0 - 1e-6
    blocks, _ = lmi_blocks("kalman_gains", aug, s.observer.beta, {"P": P, "L": P @ r.gains})
    assert np.linalg.eigvalsh(blocks)[:, -1].max() <= -s.observer.margin / 2
    # the certified rate is the tuned beta, and the gains are not a slower design's
    assert r.achieved_decay < s.observer.beta


def test_a_method_s_weights_are_suggested_only_in_its_trials(tmp_path):
    import optuna

    from testbed.tune.space import search_space

    tune = tmp_path / "t.toml"
    tune.write_text("")
    space = search_space(tune, "ts", {"method": {"choices": ["decay", "kalman_gains"]}})
    assert not any(k.startswith("separation.") for k in space.tunables)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=3))
    seen = set()
    for _ in range(12):
        settings = suggest(study.ask(), space)
        dotted = {k.split(".")[0] for k in settings if "." in k}
        assert dotted <= {settings["method"]}
        seen.add((settings["method"], bool(dotted)))
    assert seen == {("decay", False), ("kalman_gains", True)}


def test_observer_fields_set_a_table_key_and_keep_the_others():
    out = observer_fields({"beta": 0.9, "separation": {"refine": 2, "cross": 1.0}},
                          {"beta": 0.95, "separation.cross": [3.0, 1.0]})
    assert out == {"beta": 0.95, "separation": {"refine": 2, "cross": [3.0, 1.0]}}


def test_pareto_points_are_the_medians_and_the_figure_is_written(tmp_path):
    from testbed.report.pareto import pareto_figure
    from testbed.tune.compare import pareto_points

    def member(settle, cross_fa):
        return {"failure": None, "steady": {"fa": 1e-3, "fs": 1e-4}, "horizon_s": 10.0,
                "events": [
                    {"name": "fa", "event": "onset", "onset_s": 1.0, "magnitude": 0.3,
                     "settle_time_s": 0.1, "peak_error": {"fa": 0.3, "fs": 2e-3}},
                    {"name": "fs", "event": "onset", "onset_s": 3.0, "magnitude": 0.05,
                     "settle_time_s": settle, "peak_error": {"fa": cross_fa, "fs": 0.05}}]}

    results = {"a": [member(0.2, 0.01), member(None, 0.03), member(0.4, 0.02),
                     {"failure": "diverged"}]}
    (p,) = pareto_points(results)
    # never settled: the time to the end of the run (7 s); median of 0.2, 0.4, 7
    assert p.settle_s == pytest.approx(0.4) and p.cross_fa == pytest.approx(0.02)
    assert p.cross_fs == pytest.approx(2e-3) and p.failed == 1
    assert not math.isnan(p.settle_s)
    assert p.settled == (5, 6) and p.settled_median_s == pytest.approx(0.1)
    path = pareto_figure([p], tmp_path / "p.png", x="settled_median_s")
    assert path.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(("name", "tune"), [("ts_kalman_gains", "ts_designs"),
                                            ("ts_separation", "ts_separation")])
def test_the_shipped_design_settings_say_where_they_come_from(name, tune):
    from testbed.estimators.registry import resolve

    data = tomllib.loads((TUNED.parent / f"{name}.toml").read_text())
    prov, settings = data["provenance"], data["settings"]
    for key in ("tune_file", "design_set", "budget", "objective", "best_trial", "best_value"):
        assert key in prov, key
    assert prov["tune_file"] == f"scenarios/tune/{tune}.toml"
    assert settings["method"] == name.removeprefix("ts_")
    assert (REPO / prov["tune_file"]).is_file() and (REPO / prov["design_set"]).is_file()
    assert prov["trials"] == 40 and prov["design_members"] == 8  # default.toml's budget
    assert set(settings) <= set(resolve("ts").tunables)


def _error_run(aug, W, fault: int, mu: np.ndarray) -> np.ndarray:
    """``e_0 = -G_f e_fault``, ``e+ = (A_k - W_k T_k) e`` with rule weights ``mu`` (N, q):
    the premise-known blend the certificate covers (as tests/test_separation.py)."""
    e = np.zeros(aug.n1)
    e[aug.r + fault] = -1.0
    out = np.empty((mu.shape[0], aug.n1))
    for k, m in enumerate(mu):
        out[k] = e
        A, Wk, Tk = (np.tensordot(m, M, 1) for M in (aug.Qt, W, aug.Tt))
        e = (A - Wk @ Tk) @ e
    return out


@pytest.mark.parametrize("seed", [0, 1])
def test_the_tuned_kalman_gains_cross_coupling_is_below_its_certified_bound(seed):
    """On the observer's own model (ZOH rules, weights jumping every sample): a unit step
    of one fault moves the other fault's error by at most the certified energy and peak
    (measured on the error recursion, not restated)."""
    from observer.lmi.channel_bounds import cross_bounds

    s = _scenario(_tuned())
    built = build(s)
    aug = augmented_model(built.model)
    r = design_observer(s, built.model, aug=aug, params=built.params)
    scale = np.array([0.3, 0.05])
    bounds = cross_bounds(aug, r.gains, scale, margin=s.observer.margin)
    assert [b.name for b in bounds] == ["cross_0", "cross_1"]
    assert r.kappa == pytest.approx(max(b.physical for b in bounds))
    mu = np.random.default_rng(seed).dirichlet(np.ones(aug.q) * 0.3, size=600)
    for i, b in enumerate(bounds):
        assert b.bound is not None and b.max_eigenvalue <= -s.observer.margin / 2
        run = _error_run(aug, r.gains, i, mu) * scale[i]
        other = run[:, aug.r + 1 - i] / scale[1 - i]
        energy = float(np.sum(other**2))
        assert 1e-12 < energy <= b.bound**2
        assert np.abs(other).max() <= b.bound


def test_given_gains_without_a_bound_say_so():
    """Gains that do not even decay have no certified cross bound (the SDP has no point
    or its point fails the check): no bound is reported, none invented."""
    from observer.lmi.channel_bounds import cross_bounds

    s = _scenario(_tuned())
    built = build(s)
    aug = augmented_model(built.model)
    W = np.zeros((aug.q, aug.n1, aug.p))  # open loop: the faults are never corrected
    assert all(b.bound is None for b in cross_bounds(aug, W, (0.3, 0.05)))


def test_the_tuned_separation_is_certified_and_keeps_its_own_cross_bounds():
    """The shipped tuned ``separation`` settings through the run's design path: the decay
    blocks hold at the returned ``(P, L = P W)``, and the cross-coupling of its gains on
    the observer's own model stays below the bound certified for those gains."""
    from observer.lmi.channel_bounds import cross_bounds

    s = _scenario(tomllib.loads((TUNED.parent / "ts_separation.toml").read_text())["settings"])
    built = build(s)
    aug = augmented_model(built.model)
    r = design_observer(s, built.model, aug=aug, params=built.params)
    assert r.feasible, r.reason
    P = r.lyapunov["P"]
    blocks, _ = lmi_blocks("decay", aug, s.observer.beta, {"P": P, "L": P @ r.gains})
    assert np.linalg.eigvalsh(blocks)[:, -1].max() <= -s.observer.margin / 2
    scale = np.array([0.3, 0.05])
    mu = np.random.default_rng(4).dirichlet(np.ones(aug.q) * 0.3, size=600)
    for i, b in enumerate(cross_bounds(aug, r.gains, scale, margin=s.observer.margin)):
        assert b.bound is not None
        other = _error_run(aug, r.gains, i, mu)[:, aug.r + 1 - i] * scale[i] / scale[1 - i]
        assert 1e-12 < float(np.sum(other**2)) <= b.bound**2
