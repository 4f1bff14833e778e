"""The settle-time and error-after-settling definitions of testbed.metrics."""

import numpy as np

from testbed.metrics import settle_time, transient_mask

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
    from testbed.record import RunRecord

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
    from testbed.metrics import evaluate
    from testbed.record import FaultWindow
    from testbed.scenario import BoundsConfig

    f_true = np.where((t >= 0.5) & (t < 1.5), 0.2, 0.0)
    f_est = f_true.copy()
    f_est[50:55] = 0.0  # 5 samples late after the onset: settles at 0.05 s
    f_est[150:160] = 0.2  # 10 samples late after the end: 0.10 s
    rec = _record(f_est, [FaultWindow("fa", "step", 0.5, 1.5, 0.2)], f_true)
    out = evaluate(rec, BoundsConfig(settle_time_s=0.08, band_rel=0.05, transient_s=0.2,
                                     state_error={"motor_angle": 2e-3}))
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


def test_error_after_settling_excludes_transients_only():
    from testbed.metrics import evaluate
    from testbed.record import FaultWindow
    from testbed.scenario import BoundsConfig

    f_true = np.where(t >= 1.0, 0.1, 0.0)
    f_est = f_true.copy()
    f_est[100:105] = 5.0  # inside the transient after the onset at 1.0 s: excluded
    f_est[180] = 0.1 + 0.03  # outside any transient: counted
    rec = _record(f_est, [FaultWindow("fa", "step", 1.0, 5.0, 0.1)], f_true)
    sig = evaluate(rec, BoundsConfig(transient_s=0.2, fault_error={"fa": 0.02}))["signals"]
    assert np.isclose(sig["fa"]["max_abs_error_after_settling"], 0.03)
    assert not sig["fa"]["pass"]
