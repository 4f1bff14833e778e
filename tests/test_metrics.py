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
