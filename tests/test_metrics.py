"""The settle-time, steady-sample and error-after-settling definitions of testbed.run.metrics."""

import numpy as np
import pytest

from testbed.run.metrics import settle_time, transient_mask

T = 0.01
t = np.arange(200) * T


def test_settle_time_is_first_time_from_which_error_stays_in_band():
    err = np.zeros_like(t)
    err[50:60] = 1.0  # outside the band for 10 samples after the event at 0.5 s
    err[63] = 1.0  # one more excursion: settling counts from after it
    # last sample outside the band: index 63 (t = 0.63 s); settled from t = 0.64 s
    assert np.isclose(settle_time(t, err, 0.1, 0.5, 2.0), 0.14)


def test_never_settles_when_outside_at_the_next_event():
    err = np.zeros_like(t)
    err[50:100] = 1.0
    assert settle_time(t, err, 0.1, 0.5, 1.0) is None  # still outside at 0.99 s
    assert np.isclose(settle_time(t, err, 0.1, 0.5, 2.0), 0.5)


def test_nan_counts_as_outside_and_zero_error_settles_at_once():
    err = np.zeros_like(t)
    assert settle_time(t, err, 0.1, 0.5, 2.0) == 0.0
    err[70] = np.nan
    assert np.isclose(settle_time(t, err, 0.1, 0.5, 2.0), 0.21)


def test_transient_mask_covers_start_and_every_event():
    mask = transient_mask(t, np.array([1.0]), 0.2)
    assert mask[:20].all() and not mask[20:100].any()
    assert mask[100:120].all() and not mask[120:].any()


def _record(f_est_fa, windows, f_true_fa):
    """A minimal RunRecord with one fault channel 'fa' and one state."""
    from testbed.run.record import RunRecord

    n = t.size
    z = np.zeros((n, 1))
    return RunRecord(
        t=t, u=np.zeros((n, 1)), z_true=z, z_est=z + 1e-3, f_true=f_true_fa[:, None],
        f_est=f_est_fa[:, None], y=z, y_est=z, mu_true=np.ones((n, 1)),
        mu_est=np.ones((n, 1)), qpos=z, state_names=("motor_angle",), state_units=("rad",),
        fault_names=("fa",), fault_units=("V",), output_names=("x",), input_names=("u",),
        windows=windows,
    )


def test_evaluate_bands_ends_bounds_and_ramps():
    from testbed.plant.signals import FaultWindow
    from testbed.run.metrics import evaluate
    from testbed.scenario import BoundsConfig

    f_true = np.where((t >= 0.5) & (t < 1.5), 0.2, 0.0)
    f_est = f_true.copy()
    f_est[50:55] = 0.0  # 5 samples late after the onset: settles at 0.05 s
    f_est[150:160] = 0.2  # 10 samples late after the end: 0.10 s
    rec = _record(f_est, [FaultWindow("fa", "step", 0.5, 1.5, 0.2)], f_true)
    out = evaluate(rec, BoundsConfig(settle_time_s=0.08, band_rel=0.05, transient_s=0.2,
                                     steady_after_s=0.2, state_error={"motor_angle": 2e-3}))
    onset, end = out["faults"]
    assert (onset["event"], end["event"]) == ("onset", "end")
    assert np.isclose(onset["band"], 0.01) and np.isclose(onset["settle_time_s"], 0.05)
    assert np.isclose(end["settle_time_s"], 0.10)
    assert onset["pass"] and not end["pass"] and not out["pass"]
    # the state's error (1e-3) is within its bound; the fault has no bound: not checked
    assert out["signals"]["motor_angle"]["pass"] and out["signals"]["fa"]["bound"] is None
    # an absolute band wider than the late error lets the end settle at once
    loose = evaluate(rec, BoundsConfig(settle_time_s=0.08, band_abs=0.3, transient_s=0.2))
    assert all(f["settle_time_s"] == 0.0 for f in loose["faults"]) and loose["pass"]
    # a ramp onset is not a step: only its end is an event to settle
    ramp = _record(f_est, [FaultWindow("fa", "ramp", 0.5, 1.5, 0.2)], f_true)
    events = [f["event"] for f in evaluate(ramp, BoundsConfig())["faults"]]
    assert events == ["end"]


def test_error_after_settling_is_taken_on_the_steady_samples_only():
    from testbed.plant.signals import FaultWindow
    from testbed.run.metrics import evaluate
    from testbed.scenario import BoundsConfig

    f_true = np.where(t >= 1.0, 0.1, 0.0)
    f_est = f_true.copy()
    f_est[100:105] = 5.0  # within steady_after_s of the onset at 1.0 s: excluded
    f_est[180] = 0.1 + 0.03  # a steady sample: counted
    rec = _record(f_est, [FaultWindow("fa", "step", 1.0, 5.0, 0.1)], f_true)
    sig = evaluate(rec, BoundsConfig(transient_s=0.2, steady_after_s=0.2,
                                     fault_error={"fa": 0.02}))["signals"]
    assert np.isclose(sig["fa"]["max_abs_error_after_settling"], 0.03)
    assert not sig["fa"]["pass"]


def _two_fault_case():
    """fa steps 0.2 at 0.5 s (ends 1.5 s), fs steps 0.1 at 1.0 s; hand-made estimates."""
    from testbed.plant.signals import FaultWindow

    fa = np.where((t >= 0.5) & (t < 1.5), 0.2, 0.0)
    fs = np.where(t >= 1.0, 0.1, 0.0)
    fa_est, fs_est = fa.copy(), fs.copy()
    fa_est[:10] = 0.05       # initial estimate off: converged (band 0.01) from t = 0.10 s
    fa_est[50:53] = 0.0      # fa onset: 3 samples late -> settle 0.03 s, peak 0.2
    fa_est[53] = 0.26        # overshoot 0.06: outside the band, settle 0.04 s
    fs_est[55] = -0.02       # cross-coupling into fs after the fa onset: peak 0.02
    fs_est[100:102] = 0.0    # fs onset: 2 samples late -> settle 0.02 s, peak 0.1
    fa_est[101] = 0.2 + 0.07  # cross-coupling into fa after the fs onset: 0.07
    fa_est[150] = 0.2        # fa end: one sample late -> settle 0.01 s, peak 0.2
    windows = [FaultWindow("fa", "step", 0.5, 1.5, 0.2),
               FaultWindow("fs", "step", 1.0, 3.0, 0.1)]
    return np.stack([fa, fs], 1), np.stack([fa_est, fs_est], 1), windows


def test_estimator_metrics_hand_computed_peaks_settles_and_convergence():
    from testbed.run.metrics import estimator_metrics
    from testbed.scenario import BoundsConfig

    f_true, f_est, windows = _two_fault_case()
    z = np.zeros((t.size, 1))
    z_est = z.copy()
    z_est[120] = 0.5  # one state error outside every transient (0.2 s windows)
    out = estimator_metrics(t, f_true, f_est, z, z_est, windows,
                            BoundsConfig(band_rel=0.05, transient_s=0.2, steady_after_s=0.2),
                            fault_names=("fa", "fs"), state_names=("x",),
                            cost_per_sample_us=12.5)
    ev = {(e["name"], e["event"]): e for e in out["events"]}
    assert set(ev) == {("fa", "onset"), ("fa", "end"), ("fs", "onset")}  # fs ends at 3 s
    on = ev["fa", "onset"]
    assert np.isclose(on["settle_time_s"], 0.04) and np.isclose(on["band"], 0.01)
    assert np.isclose(on["peak_error"]["fa"], 0.2)       # the step itself, at 0.50 s
    assert np.isclose(on["peak_error"]["fs"], 0.02)      # cross-coupling, at 0.55 s
    fs_on = ev["fs", "onset"]
    assert np.isclose(fs_on["settle_time_s"], 0.02) and np.isclose(fs_on["band"], 0.005)
    assert np.isclose(fs_on["peak_error"]["fs"], 0.1)
    assert np.isclose(fs_on["peak_error"]["fa"], 0.07)   # cross-coupling, at 1.01 s
    end = ev["fa", "end"]
    assert np.isclose(end["settle_time_s"], 0.01) and np.isclose(end["peak_error"]["fa"], 0.2)
    assert np.isclose(end["peak_error"]["fs"], 0.0)
    assert np.isclose(out["peak_transient_error"]["fa"], 0.2)
    assert np.isclose(out["peak_transient_error"]["fs"], 0.1)
    assert np.isclose(out["slowest_settle_s"], 0.04)
    conv = out["convergence"]
    assert np.isclose(conv["per_fault"]["fa"], 0.10) and conv["per_fault"]["fs"] == 0.0
    assert np.isclose(conv["all"], 0.10) and np.isclose(conv["until_s"], 0.5)
    # not steady: [0, 0.2), [0.5, 0.7), [1.0, 1.2), [1.5, 1.7): every fault error above
    # lies inside one, the state error at 1.20 s does not
    assert out["signals"]["fa"]["max_abs_error_after_settling"] == 0.0
    assert np.isclose(out["signals"]["x"]["max_abs_error_after_settling"], 0.5)
    assert np.isclose(out["signals"]["x"]["rmse"], np.sqrt(0.25 / t.size))
    assert out["cost_per_sample_us"] == 12.5


def test_peak_window_stops_at_the_next_event():
    from testbed.run.metrics import estimator_metrics
    from testbed.scenario import BoundsConfig

    f_true, f_est, windows = _two_fault_case()
    z = np.zeros((t.size, 1))
    # transient 0.8 s: the fa-onset window [0.5, 1.3) is cut at the fs onset (1.0 s), so the
    # 0.1 fs step at 1.0 s is not counted as cross-coupling of the fa onset
    out = estimator_metrics(t, f_true, f_est, z, z, windows, BoundsConfig(transient_s=0.8),
                            fault_names=("fa", "fs"), state_names=("x",))
    on = next(e for e in out["events"] if e["name"] == "fa" and e["event"] == "onset")
    assert np.isclose(on["peak_error"]["fs"], 0.02)
    assert out["cost_per_sample_us"] is None


def test_never_converging_start_is_none():
    from testbed.plant.signals import FaultWindow
    from testbed.run.metrics import estimator_metrics
    from testbed.scenario import BoundsConfig

    f_true = np.where(t >= 1.0, 0.2, 0.0)[:, None]
    f_est = f_true + 0.5 * (t < 1.0)[:, None]  # wrong until the event
    z = np.zeros((t.size, 1))
    out = estimator_metrics(t, f_true, f_est, z, z, [FaultWindow("fa", "step", 1.0, 5.0, 0.2)],
                            BoundsConfig(), fault_names=("fa",), state_names=("x",))
    assert out["convergence"]["per_fault"]["fa"] is None and out["convergence"]["all"] is None


def test_channel_without_windows_has_no_convergence_time_and_is_left_out():
    from testbed.plant.signals import FaultWindow
    from testbed.run.metrics import estimator_metrics
    from testbed.scenario import BoundsConfig

    fs = np.where(t >= 1.0, 0.1, 0.0)
    f_true = np.stack([np.zeros_like(t), fs], 1)  # fa: no window (sensor fault only)
    f_est = f_true.copy()
    f_est[:30, 1] = 0.02  # fs off by 0.02 > band 0.005 until 0.30 s
    z = np.zeros((t.size, 1))
    out = estimator_metrics(t, f_true, f_est, z, z, [FaultWindow("fs", "step", 1.0, 5.0, 0.1)],
                            BoundsConfig(), fault_names=("fa", "fs"), state_names=("x",))
    conv = out["convergence"]
    assert conv["per_fault"]["fa"] is None and conv["band"]["fa"] == 0.0
    assert np.isclose(conv["per_fault"]["fs"], 0.30) and np.isclose(conv["all"], 0.30)


def test_every_estimator_gets_the_same_metrics_keys_and_its_own_numbers():
    from types import SimpleNamespace

    from testbed.plant.signals import FaultWindow
    from testbed.run.metrics import estimators_metrics
    from testbed.scenario import BoundsConfig

    f_true = np.where((t >= 0.5) & (t < 1.5), 0.2, 0.0)
    f_est = f_true.copy()
    f_est[50:55] = 0.0
    f_est[150:160] = 0.2
    rec = _record(f_est, [FaultWindow("fa", "step", 0.5, 1.5, 0.2)], f_true)
    bounds = BoundsConfig(band_rel=0.05, transient_s=0.2)
    other = SimpleNamespace(f_est=f_true[:, None] + 0.001, z_est=rec.z_true,
                            cost_per_sample_us=3.0)
    out = estimators_metrics(rec, bounds, {"ekf": other}, ts_cost_per_sample_us=1.0)
    assert set(out) == {"ts", "ekf"} and out["ts"].keys() == out["ekf"].keys()
    # the other estimator: a constant 0.001 error, inside the 0.01 band from the start
    assert all(e["settle_time_s"] == 0.0 for e in out["ekf"]["events"])
    assert np.isclose(out["ekf"]["signals"]["fa"]["rmse"], 0.001)
    assert out["ekf"]["cost_per_sample_us"] == 3.0 and out["ts"]["cost_per_sample_us"] == 1.0


def test_the_bias_is_the_signed_mean_over_the_steady_samples():
    """A constant offset of -0.02 with a spike of +5 within steady_after_s of an event at
    t = 2 s: the bias is -0.02 exactly (the spike is excluded, the sign kept), the max |e|
    after settling 0.02."""
    from testbed.run.metrics import _signal_errors
    from testbed.scenario import BoundsConfig

    t = np.arange(0, 6, 0.01)
    err = np.full(t.shape, -0.02)
    err[(t >= 2.0) & (t < 2.5)] = 5.0
    stats = _signal_errors(t, [("fa", err)], np.array([0.0, 2.0]),
                           BoundsConfig(steady_after_s=1.0))
    rmse, max_after, bias = stats["fa"]
    assert bias == pytest.approx(-0.02, abs=1e-15)
    assert max_after == pytest.approx(0.02, abs=1e-15)
    assert rmse > 1.0  # the spike counts in the rmse over the whole run


def test_band_abs_per_fault_uses_each_fault_s_unit():
    """band_abs as a table: fa's floor in V, fs's in rad; a plain number serves both."""
    from testbed.scenario import BoundsConfig

    per = BoundsConfig(band_abs={"fa": 0.02, "fs": 0.001})
    assert per.band_abs_for("fa") == 0.02 and per.band_abs_for("fs") == 0.001
    assert BoundsConfig(band_abs={"fa": 0.02}).band_abs_for("fs") == 0.0
    assert BoundsConfig(band_abs=0.005).band_abs_for("fs") == 0.005
    with pytest.raises(ValueError):
        BoundsConfig(band_abs={"fx": 0.1})


# ---- one definition of steady error for every estimator (issue 15 part 1) -------------
# A 40 s record at T = 0.01 s: fa steps 0.2 V on [10, 25), fs 0.05 rad from 15 s to the end.
T_LONG = np.arange(4000) * 0.01


def _faults_long():
    from testbed.plant.signals import FaultWindow

    fa = np.where((T_LONG >= 10.0) & (T_LONG < 25.0), 0.2, 0.0)
    fs = np.where(T_LONG >= 15.0, 0.05, 0.0)
    windows = [FaultWindow("fa", "step", 10.0, 25.0, 0.2),
               FaultWindow("fs", "step", 15.0, 40.0, 0.05)]
    return np.stack([fa, fs], 1), windows


def _estimate(f_true, tau, steady, cross=0.0):
    """Each channel's error: after every change of that channel, the step decaying with
    time constant ``tau``; plus a constant ``steady`` error; plus, after a change of the
    OTHER channel, ``cross`` decaying with ``tau`` (cross-coupling)."""
    err = np.full(f_true.shape, steady)
    for c in range(2):
        jumps = np.flatnonzero(np.diff(f_true[:, c])) + 1
        for j in jumps:
            step = f_true[j, c] - f_true[j - 1, c]
            since = T_LONG - T_LONG[j]
            decay = np.where(since >= 0, np.exp(-np.maximum(since, 0.0) / tau), 0.0)
            err[:, c] -= step * decay
            err[:, 1 - c] += cross * decay
    return f_true + err


def _scores(f_est, bounds):
    from testbed.run.metrics import estimator_metrics

    f_true, windows = _faults_long()
    z = np.zeros((T_LONG.size, 1))
    out = estimator_metrics(T_LONG, f_true, f_est, z, z, windows, bounds,
                            fault_names=("fa", "fs"), state_names=("x",))
    return out["signals"]


def test_steady_mask_is_a_stated_distance_from_the_start_and_every_change():
    from testbed.run.metrics import steady_mask

    mask = steady_mask(T_LONG, np.array([10.0, 15.0, 25.0]), 5.0)
    steady_t = T_LONG[mask]
    # [5, 10), [20, 25), [30, 40): every sample 5 s or more after t = 0 and after each
    # change at or before it
    assert np.isclose(steady_t.min(), 5.0) and steady_t.size == 500 + 500 + 1000
    assert not mask[(T_LONG >= 10.0) & (T_LONG < 20.0)].any()
    assert mask[(T_LONG >= 20.0) & (T_LONG < 25.0)].all()


def test_a_slow_estimator_with_a_small_steady_error_scores_that_error():
    from testbed.scenario import BoundsConfig

    f_true, _ = _faults_long()
    # slow: time constant 0.5 s (0.2 e^{-10} ~ 1e-5 left after 5 s), steady error 1e-3
    slow = _estimate(f_true, tau=0.5, steady=1e-3)
    sig = _scores(slow, BoundsConfig())
    assert sig["fa"]["max_abs_error_after_settling"] == pytest.approx(1e-3, rel=0.02)
    assert sig["fa"]["mean_error_after_settling"] == pytest.approx(1e-3, rel=0.02)
    assert sig["fs"]["max_abs_error_after_settling"] == pytest.approx(1e-3, rel=0.02)
    # the old 1 s window would have scored its tail: 0.2 e^{-2} = 0.027 V
    old = _scores(slow, BoundsConfig(steady_after_s=1.0))
    assert old["fa"]["max_abs_error_after_settling"] > 0.02


def test_a_fast_estimator_with_a_large_steady_error_scores_that_error():
    from testbed.scenario import BoundsConfig

    f_true, _ = _faults_long()
    fast = _estimate(f_true, tau=0.01, steady=-0.02)  # settles in 0.05 s, biased 0.02
    sig = _scores(fast, BoundsConfig())
    assert sig["fa"]["max_abs_error_after_settling"] == pytest.approx(0.02, rel=1e-9)
    assert sig["fa"]["mean_error_after_settling"] == pytest.approx(-0.02, rel=1e-9)


def test_a_bound_is_not_passed_by_hiding_a_slow_tail():
    """A slow estimator (time constant 3 s: 0.2 e^{-5/3} = 0.038 V left 5 s after a change)
    fails a 0.01 V bound that a fast, slightly biased one passes: its tail beyond
    steady_after_s is its steady error, and no window of its own hides it.  Both are scored
    on the same samples, so the fast one's cross-coupling after the OTHER channel's change
    (a 0.5 spike, gone in 0.3 s) does not fail it either."""
    from testbed.run.metrics import judge
    from testbed.scenario import BoundsConfig

    f_true, _ = _faults_long()
    bounds = BoundsConfig(fault_error={"fa": 0.01, "fs": 0.01})
    slow = _estimate(f_true, tau=3.0, steady=1e-4)
    fast = _estimate(f_true, tau=0.05, steady=5e-3, cross=0.5)
    slow_sig, fast_sig = _scores(slow, bounds), _scores(fast, bounds)
    assert slow_sig["fa"]["max_abs_error_after_settling"] > 0.03
    assert fast_sig["fa"]["max_abs_error_after_settling"] == pytest.approx(5e-3, rel=1e-6)

    def verdict(sig):
        metrics = {"events": [], "signals": sig}
        return judge(metrics, bounds, ("x",))["signals"]["fa"]["pass"]

    assert not verdict(slow_sig) and verdict(fast_sig)


def test_a_bound_without_a_steady_sample_is_bad_input(tmp_path):
    from testbed.scenario import ScenarioError, load_scenario

    with pytest.raises(ScenarioError, match=r"bounds\.steady_after_s: 20\.0 s .* no steady"):
        load_scenario("paper", bounds={"steady_after_s": 20.0})
    # without a bound on the error after settling nothing needs steady samples
    assert load_scenario("paper", bounds={"steady_after_s": 20.0, "fault_error": {},
                                          "state_error": {}}).bounds.steady_after_s == 20.0
