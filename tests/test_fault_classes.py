"""The benchmark's fault classes in the plant and the sensors (testbed.plant.signals).

Loss of actuator effectiveness (the motor receives (1 - a) u, the record's fa is -a u),
sensor gain errors, noise bursts, intermittent faults as pulses, and the class names
(testbed.diagnosis.classes), each checked against its definition in docs/diagnosis.md.
"""

from __future__ import annotations

import numpy as np
import pytest

from testbed.diagnosis.classes import CLASSES, fault_class
from testbed.plant.signals import FaultSchedule, SensorSampler
from testbed.robot.parameters import STATE_NAMES
from testbed.run.build import build
from testbed.run.simulate import simulate
from testbed.scenario import FaultConfig, load_scenario


def _scenario(faults, **over):
    return load_scenario("paper", faults=faults, horizon_s=over.pop("horizon_s", 4.0),
                         baselines=[], detection=None,
                         bounds={"fault_error": {}, "state_error": {}}, **over)


def test_actuator_gain_is_minus_a_u_and_the_motor_receives_one_minus_a_u():
    a = 0.4
    faulty = _scenario([{"channel": "actuator", "kind": "gain", "start_s": 0.0, "end_s": 4.0,
                         "magnitude": a}])
    trace = simulate(faulty, build(faulty).plant)
    np.testing.assert_allclose(trace.f_true[:, 0], -a * trace.u[:, 0], rtol=0, atol=1e-15)
    # the same plant driven by (1 - a) u without a fault
    scaled = _scenario([], input={"kind": "sines", "amplitudes": [0.5 * (1 - a), 0.2 * (1 - a)],
                                  "frequencies_rad_s": [0.5, 1.3]})
    ref = simulate(scaled, build(scaled).plant)
    np.testing.assert_allclose(trace.z_true, ref.z_true, rtol=0, atol=1e-10)
    assert np.max(np.abs(trace.z_true[:, 2])) > 1e-2  # the motor moved


def test_sensor_gain_reads_one_plus_e_y():
    e = -0.25
    s = _scenario([{"channel": "sensor", "kind": "gain", "start_s": 1.0, "end_s": 3.0,
                    "magnitude": e}])
    trace = simulate(s, build(s).plant)
    col = list(s.sampling.outputs).index("link_angle")
    thl = trace.z_true[:, STATE_NAMES.index("link_angle")]
    on = (trace.t >= 1.0 - 1e-12) & (trace.t < 3.0 - 1e-12)
    np.testing.assert_allclose(trace.f_true[:, 1], np.where(on, e * thl, 0.0), atol=1e-15)
    np.testing.assert_allclose(trace.y[:, col], (1 + np.where(on, e, 0.0)) * thl, atol=1e-15)


def test_noise_burst_draws_after_the_sensor_noise_and_only_in_its_window():
    sensors = {"link_angle": {"noise_std": 1e-4}}
    plain = _scenario([], sampling={"sensors": sensors}, seed=3)
    burst = _scenario([{"channel": "sensor", "kind": "noise", "start_s": 1.0, "end_s": 3.0,
                        "magnitude": 0.01}], sampling={"sensors": sensors}, seed=3)
    t = np.arange(plain.n_samples) * plain.sampling.sample_time_s
    a = SensorSampler(plain, FaultSchedule.from_scenario(plain, t), np.random.default_rng(3),
                      STATE_NAMES)
    b = SensorSampler(burst, FaultSchedule.from_scenario(burst, t), np.random.default_rng(3),
                      STATE_NAMES)
    np.testing.assert_array_equal(a.noise, b.noise)  # the scenario's own noise unchanged
    np.testing.assert_array_equal(a.dropped, b.dropped)
    assert a.burst is None
    on = (t >= 1.0 - 1e-12) & (t < 3.0 - 1e-12)
    assert np.all(b.burst[~on] == 0)
    assert np.std(b.burst[on]) == pytest.approx(0.01, rel=0.15)


def test_intermittent_fault_is_one_window_per_pulse():
    s = _scenario([{"channel": "actuator", "kind": "intermittent", "start_s": 1.0,
                    "end_s": 3.5, "magnitude": 0.3, "period_s": 1.0, "duty": 0.4}])
    t = np.arange(s.n_samples) * s.sampling.sample_time_s
    sched = FaultSchedule.from_scenario(s, t)
    edges = [x for w in sched.windows for x in (w.onset_s, w.end_s)]
    assert edges == pytest.approx([1.0, 1.4, 2.0, 2.4, 3.0, 3.4])
    on = np.zeros(t.size, dtype=bool)
    for w in sched.windows:
        on |= (t >= w.onset_s - 1e-12) & (t < w.end_s - 1e-12)
    np.testing.assert_array_equal(sched.actuator, np.where(on, 0.3, 0.0))


@pytest.mark.parametrize(("faults", "expected"), [
    ([], "none"),
    ([{"channel": "actuator", "start_s": 1, "end_s": 2, "magnitude": 0.3}], "offset_actuator"),
    ([{"channel": "sensor", "kind": "ramp", "start_s": 1, "end_s": 2, "magnitude": 0.1}],
     "drift_sensor"),
    ([{"channel": "actuator", "kind": "gain", "start_s": 1, "end_s": 2, "magnitude": 0.5}],
     "gain_actuator"),
    ([{"channel": "sensor", "kind": "noise", "start_s": 1, "end_s": 2, "magnitude": 0.01}],
     "precision_loss"),
    ([{"channel": "sensor", "kind": "stuck", "start_s": 1, "end_s": 2}], "stuck"),
    ([{"channel": "actuator", "start_s": 1, "end_s": 3, "magnitude": 0.3},
      {"channel": "sensor", "start_s": 2, "end_s": 4, "magnitude": 0.05}], "simultaneous"),
    ([{"channel": "actuator", "start_s": 1, "end_s": 2, "magnitude": 0.3},
      {"channel": "sensor", "start_s": 3, "end_s": 4, "magnitude": 0.05}], "mixed"),
])
def test_fault_class(faults, expected):
    assert fault_class([FaultConfig(**f) for f in faults]) == expected
    assert expected in CLASSES
