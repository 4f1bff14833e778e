"""testbed.run.simulate: its two paths, one mujoco.rollout and the per-sample loop, agree.

An open-loop input on a plant without constraints runs its physics in one
``mujoco.rollout`` and samples the sensors on whole columns; a feedback law, a plant with
constraints or a run in which MuJoCo warns runs sample by sample.  Every array of the
trace must be the loop's bit for bit, on every shipped scenario with an open-loop input
(the first 22 s: the first fault windows) and on the input kinds and plant effects no
shipped scenario has (steps, chirp, delays, saturation, drops).
"""

import numpy as np
import pytest

from testbed.run import simulate as sim
from testbed.run.build import build
from testbed.scenario import (
    list_scenarios,
    load_scenario,
    read_scenario_data,
    resolve_scenario_path,
)

TRACE_ARRAYS = ("t", "u", "z_true", "y", "f_true", "qpos", "noise_std", "quantisation")


def _loop_trace(scenario, plant) -> dict:
    """The per-sample loop's arrays, whatever simulate() would choose."""
    t, run = sim._prepare(scenario)
    ic = scenario.plant.initial
    plant.reset(ic.motor_angle, ic.link_angle, ic.motor_velocity, ic.link_velocity)
    rows = sim._loop_samples(run, plant, None)
    return {"t": t, "u": rows.u, "z_true": rows.z_true, "y": sim._delayed(rows.y, run.y_delay),
            "f_true": rows.f_true, "qpos": rows.qpos, "noise_std": run.sensors.noise_std,
            "quantisation": run.sensors.quantisation, "warnings": plant.check_warnings()}


def _assert_same(trace, loop: dict) -> None:
    for name in TRACE_ARRAYS:
        assert np.array_equal(getattr(trace, name), loop[name], equal_nan=True), name
    assert trace.warnings == loop["warnings"]


OPEN_LOOP = [p.stem for p in list_scenarios() if load_scenario(p).input.kind != "pd"]


def _first_seconds(name: str, horizon_s: float = 22.0):
    """The scenario over its first ``horizon_s`` (the faults that start in it)."""
    data = read_scenario_data(resolve_scenario_path(name))
    faults = [f for f in data.get("faults", []) if f["start_s"] < horizon_s]
    return load_scenario(name, horizon_s=min(data["horizon_s"], horizon_s), faults=faults)


@pytest.mark.parametrize("name", OPEN_LOOP)
def test_rollout_is_the_loop_on_every_shipped_open_loop_scenario(name):
    scenario = _first_seconds(name)
    plant = build(scenario).plant
    trace = sim.simulate(scenario, plant)
    # worn_robot's plant has Coulomb friction: the loop (test_a_plant_with_constraints_...)
    assert trace.path == ("rollout" if plant.constraint_free else "loop")
    _assert_same(trace, _loop_trace(scenario, plant))


#: Short runs: the bounds' steady samples from 0.5 s after each change (they leave some).
SHORT = {"steady_after_s": 0.5}

#: Faults inside a 5 s run: an actuator and a sensor step that overlap.
FAULTS = [{"channel": "actuator", "start_s": 1.0, "end_s": 3.0, "magnitude": 0.3},
          {"channel": "sensor", "start_s": 2.0, "end_s": 4.0, "magnitude": 0.05}]

EFFECTS = {
    "steps, delays, saturation, drops": {
        "faults": FAULTS,
        "input": {"kind": "steps", "times_s": [0.5, 2.0, 3.1], "values": [0.8, -1.5, 0.3],
                  "limit_v": 1.2},
        "plant": {"perturb": {"input_delay_samples": 3, "measurement_delay_samples": 2,
                              "ctrl_limit_v": 0.9}},
        "sampling": {"drop_probability": 0.1,
                     "sensors": {"link_angle": {"noise_std": 1e-3, "quantisation": 1e-3}}},
    },
    "chirp, no sensor fault": {  # on actuator_only: fa alone, no fs channel
        "input": {"kind": "chirp", "amplitude": 0.7, "f0_hz": 0.1, "f1_hz": 2.0},
        "faults": FAULTS[:1],
    },
}


@pytest.mark.parametrize("overrides", EFFECTS.values(), ids=EFFECTS.keys())
def test_rollout_is_the_loop_on_the_other_inputs_and_plant_effects(overrides):
    base = "paper" if len(overrides["faults"]) == 2 else "actuator_only"
    scenario = load_scenario(base, horizon_s=5.0, bounds=SHORT, **overrides)
    plant = build(scenario).plant
    trace = sim.simulate(scenario, plant)
    assert trace.path == "rollout"
    _assert_same(trace, _loop_trace(scenario, plant))


def test_a_plant_with_constraints_runs_the_loop():
    # Coulomb friction: a constraint row whose solver starts from the last step's qacc, so
    # the accelerations that mj_forward gives at a sample depend on the steps before it
    # (the rollout's states are the loop's, its accelerations differ in the last bit)
    scenario = load_scenario("paper", horizon_s=5.0, faults=FAULTS, bounds=SHORT,
                             plant={"perturb": {"motor_frictionloss_nm": 0.01}})
    plant = build(scenario).plant
    assert not plant.constraint_free
    trace = sim.simulate(scenario, plant)
    assert trace.path == "loop"
    _assert_same(trace, _loop_trace(scenario, plant))


def test_a_run_in_which_mujoco_warns_runs_the_loop():
    # 1e9 rad/s on the motor: qacc ~ -1.2e10 > mjMAXVAL, MuJoCo warns (BADQACC), resets the
    # state and goes on in the loop, whereas mujoco.rollout stops stepping at a warning
    scenario = load_scenario("paper", horizon_s=2.0, faults=[], bounds=SHORT,
                             plant={"initial": {"motor_velocity": 1e9}})
    plant = build(scenario).plant
    _, run = sim._prepare(scenario)
    plant.reset(motor_velocity=1e9)
    assert sim._rollout_samples(run, plant) is None
    trace = sim.simulate(scenario, plant)
    assert trace.path == "loop" and trace.warnings
    _assert_same(trace, _loop_trace(scenario, plant))


def test_the_simulation_thread_is_simulate_and_raises_its_error(monkeypatch):
    """run_scenario steps the plant in a thread (Simulation) while it solves the design."""
    scenario = load_scenario("paper", horizon_s=3.0, faults=FAULTS, bounds=SHORT)
    threaded = sim.Simulation(scenario, build(scenario).plant).trace()
    inline = sim.simulate(scenario, build(scenario).plant)
    _assert_same(threaded, {**{k: getattr(inline, k) for k in TRACE_ARRAYS},
                            "warnings": inline.warnings})

    def broken(*args, **kwargs):
        raise ValueError("set_input: input and fault must be finite")

    monkeypatch.setattr(sim, "simulate", broken)
    simulation = sim.Simulation(scenario, build(scenario).plant)
    with pytest.raises(ValueError, match="must be finite"):
        simulation.trace()


def test_a_simulation_the_caller_started_gives_the_same_run():
    """``testbed run`` starts the physics on the opened plant before building the rest;
    run_scenario then uses that simulation: every array of the record is the same."""
    from testbed.run.pipeline import run_scenario

    scenario = load_scenario("paper", horizon_s=3.0, faults=FAULTS, bounds=SHORT)
    plant = sim.open_plant(scenario)
    started = sim.Simulation(scenario, plant)
    early = run_scenario(scenario, built=build(scenario, plant), simulation=started)
    plain = run_scenario(scenario)
    assert early.summary.timing.simulate_s > 0
    for name, value in vars(plain.record).items():
        if isinstance(value, np.ndarray):
            assert np.array_equal(getattr(early.record, name), value, equal_nan=True), name
