"""Calibration of the detection thresholds and the fault-diagnosis benchmark (issue 18).

:mod:`~testbed.benchmark.calibrate` (``testbed calibrate``: thresholds for a target
false-alarm rate from fault-free members, :mod:`~testbed.benchmark.extreme` the fit),
:mod:`~testbed.benchmark.bench` (``testbed benchmark``: every estimator on the test set)
and :mod:`~testbed.benchmark.leaderboard` (its tables and plots). Beside
:mod:`testbed.sweep` in the layout: it runs members on the sweep's executors
(:mod:`~testbed.benchmark.jobs`) and imports the sweep and everything below it.
"""
