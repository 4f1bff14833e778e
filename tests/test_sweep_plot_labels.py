"""Categorical tick labels of the sweep figures (testbed/sweep/plots.py)."""

import warnings

import matplotlib

matplotlib.use("Agg")

from testbed.sweep import plots

SENSORS = [
    {"motor_angle": {"noise_std": s}, "link_angle": {"noise_std": s},
     "motor_velocity": {"noise_std": 10 * s}} for s in (5e-5, 1e-4, 2e-4)
]


def test_short_labels_are_kept_whole():
    assert plots._tick_label(0, "[0.3, 0.1]") == "[0.3, 0.1]"


def test_long_labels_are_numbered_and_cut_to_the_limit():
    labels = [str(v) for v in SENSORS]
    ticks = [plots._tick_label(i, label) for i, label in enumerate(labels)]
    assert all(len(t) == plots.MAX_TICK_LABEL for t in ticks)
    assert [t.split(" ", 1)[0] for t in ticks] == ["[1]", "[2]", "[3]"]
    assert len(set(ticks)) == 3
    assert ticks[0].endswith("\u2026")


def test_a_metric_figure_over_long_categorical_values_keeps_its_layout(tmp_path):
    rows = [{"sampling.sensors": v, "pass": i % 2 == 0, "error_after_settling.fa": 1e-3 * (i + 1),
             "settle_s.fa.onset.0": 0.1 * (i + 1)} for i, v in enumerate(SENSORS * 2)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # "constrained_layout not applied" was raised here
        plots._metric_plot(rows, "sampling.sensors", tmp_path / "m.png")
    assert (tmp_path / "m.png").stat().st_size > 0
