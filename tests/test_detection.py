"""The decision rule and its scoring (testbed.diagnosis) on synthetic traces, by definition.

Every expected number here is worked out by hand from docs/diagnosis.md: the latch with
its persistence, the CUSUM against its recursion, detection delays, the first alarmed
channel and isolation, false alarms outside the attribution intervals, time to clear.
"""

from __future__ import annotations

import numpy as np
import pytest

from testbed.diagnosis import judge_detection, run_detection
from testbed.diagnosis.detection import alarms, latch, persistent_level, statistic
from testbed.diagnosis.scoring import false_alarm_runs, score_alarms
from testbed.plant.signals import FaultWindow
from testbed.scenario.detection import DetectionConfig

T = 0.01


def _t(n: int) -> np.ndarray:
    return np.arange(n) * T


def test_latch_raises_after_n_and_clears_after_n():
    e = np.array([0, 1, 1, 0, 1, 1, 1, 0, 1, 0, 0, 0, 1], dtype=bool)
    a = latch(e, 3)
    # raised at index 6 (e[4..6] all true); held through the single gaps; cleared at 11
    # (e[9..11] all false); the lone exceedance at 12 does not raise it again.
    expected = np.zeros(e.size, dtype=bool)
    expected[6:11] = True
    np.testing.assert_array_equal(a, expected)
    np.testing.assert_array_equal(latch(e, 1), e)


def test_persistent_level_is_the_threshold_a_window_just_alarms_at():
    rng = np.random.default_rng(3)
    s = np.abs(rng.standard_normal(400))
    level = persistent_level(s, 4)
    m = level.max()
    assert latch(s > m - 1e-12, 4).any()
    assert not latch(s > m, 4).any()


def test_cusum_matches_its_recursion_and_starts_at_arming():
    rng = np.random.default_rng(0)
    f = 0.02 * rng.standard_normal(500) + np.r_[np.zeros(250), 0.05 * np.ones(250)]
    nu, k_arm = 0.01, 40
    s = statistic(f, kind="cusum", k_arm=k_arm, drift=nu)
    gp = gm = 0.0
    ref = np.zeros(f.size)
    for k in range(k_arm, f.size):
        gp = max(0.0, gp + f[k] - nu)
        gm = max(0.0, gm - f[k] - nu)
        ref[k] = max(gp, gm)
    np.testing.assert_allclose(s, ref, rtol=0, atol=1e-12)
    assert np.all(s[:k_arm] == 0)


def test_capped_cusum_clears_within_its_bound_and_keeps_first_exceedances():
    f = np.r_[np.zeros(100), 0.3 * np.ones(400), np.zeros(300)]
    nu, tau, cap = 0.01, 0.2, 2.0
    free = statistic(f, kind="cusum", k_arm=0, drift=nu)
    capped = statistic(f, kind="cusum", k_arm=0, drift=nu, cap=cap * tau)
    np.testing.assert_array_equal(np.argmax(free > tau), np.argmax(capped > tau))
    assert capped.max() == pytest.approx(cap * tau)
    # after the fault (k = 500) it falls by nu per sample: below tau within (cap - 1) tau / nu
    below = np.flatnonzero(capped[500:] <= tau)[0]
    assert below <= (cap - 1) * tau / nu + 1
    assert np.all(free[500:560] > tau)  # uncapped, it is still far above
    a = alarms(_t(800), f[:, None], ["fa"], {"fa": tau}, statistic_kind="cusum",
               persistence=1, arm_after_s=0.0, cusum_drift={"fa": nu}, cusum_cap=cap)
    assert not a[500 + below:, 0].any() and a[101:500, 0].all()


def test_a_nan_estimate_is_an_exceedance():
    f = np.zeros(50)
    f[20:30] = np.nan
    a = alarms(_t(50), f[:, None], ["fa"], {"fa": 1.0}, statistic_kind="band",
               persistence=2, arm_after_s=0.0)
    assert a[21:30, 0].all() and not a[:21, 0].any()


def _windows(*spec):
    return [FaultWindow(name, "step", on, end, 1.0) for name, on, end in spec]


def _score(a, windows, *, arm=0.1, allowance=0.1):
    return score_alarms(_t(a.shape[0]), a, ["fa", "fs"], windows, arm_after_s=arm,
                        clear_allowance_s=allowance)


def test_delay_first_channel_isolation_and_clear():
    a = np.zeros((200, 2), dtype=bool)
    a[53:85, 0] = True            # fa fault on [0.5, 0.8): raised 3 samples late, off 0.05 s
    a[54:56, 1] = True            # cross-coupling: fs alarms briefly, fs has no fault
    s = _score(a, _windows(("fa", 0.5, 0.8)))
    (e,) = s["events"]
    assert e["detected"] and e["delay_s"] == pytest.approx(0.03)
    assert e["first_alarm"] == ["fa"] and e["isolated"] is True
    assert e["isolation_delay_s"] == pytest.approx(0.03)
    assert e["wrong_channel"] == ["fs"]
    assert e["clear_s"] == pytest.approx(0.05)
    assert s["missed"] == 0 and s["false_alarms"] == 0


def test_a_wrong_first_channel_is_no_isolation():
    a = np.zeros((200, 2), dtype=bool)
    a[52:90, 1] = True            # fs raised first though only fa is faulty
    a[55:85, 0] = True
    (e,) = _score(a, _windows(("fa", 0.5, 0.8)))["events"]
    assert e["delay_s"] == pytest.approx(0.02) and e["first_alarm"] == ["fs"]
    assert e["isolated"] is False


def test_false_alarms_outside_the_attribution_intervals():
    a = np.zeros((300, 2), dtype=bool)
    a[5:8, 0] = True              # before arming (0.1 s): ignored
    a[20:25, 0] = True            # a false alarm
    a[30:33, 1] = True            # another (fs)
    a[120:160, 0] = True          # fault fa on [1.2, 1.5) + 0.1 s allowance: covered...
    a[160:175, 0] = True          # ... until 1.6 s: the tail past it is one more false alarm
    s = _score(a, _windows(("fa", 1.2, 1.5)))
    assert s["false_alarms"] == 3
    assert s["false_alarms_by_channel"] == {"fa": 2, "fs": 1}
    covered = 10 + 40              # samples before 0.1 s and in [1.2, 1.6)
    assert s["fault_free_s"] == pytest.approx((300 - covered) * T)
    assert s["false_alarms_per_hour"] == pytest.approx(3 / s["fault_free_s"] * 3600)
    (e,) = s["events"]
    assert e["clear_s"] == pytest.approx(0.25)  # still on at the allowance's end: first off


def test_missed_when_no_alarm_rises_and_already_on_counts_only_if_continuing():
    a = np.zeros((400, 2), dtype=bool)
    s = _score(a, _windows(("fa", 1.0, 1.5)))
    assert s["missed"] == 1 and s["events"][0]["delay_s"] is None
    # two pulses 0.05 s apart, the alarm held across the gap: the second is continuing
    a[105:257, 0] = True
    s = _score(a, _windows(("fa", 1.0, 1.5), ("fa", 1.55, 2.5)))
    first, second = s["events"]
    assert first["delay_s"] == pytest.approx(0.05) and first["clear_s"] is None
    assert second["detected"] and second["continuing"] and second["delay_s"] == 0.0
    # an alarm that was on before the fault, outside any fault: not a detection
    b = np.zeros((400, 2), dtype=bool)
    b[50:300, 0] = True
    assert _score(b, _windows(("fa", 1.0, 1.5)))["missed"] == 1


def test_false_alarm_runs():
    assert false_alarm_runs(np.array([1, 1, 0, 1, 0, 0, 1], dtype=bool)) == 3
    assert false_alarm_runs(np.zeros(5, dtype=bool)) == 0


def test_run_detection_and_judge():
    t = _t(300)
    f = np.zeros((300, 2))
    f[150:, 0] = 0.3
    cfg = DetectionConfig(thresholds="none", arm_after_s=0.1, persistence=2,
                          max_missed=0, max_false_alarms=0, max_delay_s=0.015)
    scores, arrays = run_detection(cfg, {"x": {"fa": 0.1, "fs": 0.1}}, t, {"x": f},
                                   _windows(("fa", 1.5, 3.0)), ["fa", "fs"])
    e = scores["x"]["events"][0]
    assert e["delay_s"] == pytest.approx(0.01) and arrays["x"][151:, 0].all()
    assert judge_detection(cfg, scores, "x") == (True, None)
    strict = cfg.model_copy(update={"max_delay_s": 0.005})
    passed, why = judge_detection(strict, scores, "x")
    assert not passed and "fa at 1.5 s" in why


def test_a_rise_at_the_onset_sample_is_not_the_faults():
    # the estimate of the onset sample is a prediction from outputs before the fault
    a = np.zeros((200, 2), dtype=bool)
    a[100:103, 0] = True          # rises at the onset sample (t = 1.0) and falls again
    a[110:150, 0] = True          # rises again: this is the detection
    (e,) = _score(a, _windows(("fa", 1.0, 1.5)))["events"]
    assert e["delay_s"] == pytest.approx(0.10) and e["isolation_delay_s"] == pytest.approx(0.10)
