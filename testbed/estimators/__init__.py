"""The estimators of a run: the T-S observer's adapter and the baselines beside it.

:mod:`~testbed.estimators.base` (what every estimator produces), :mod:`~testbed.estimators.ts`
(observer (17) over a record), :mod:`~testbed.estimators.ekf` and
:mod:`~testbed.estimators.kalman` (the baselines), :mod:`~testbed.estimators.noise_rule`
(their shared ``Q``/``R`` rule) and :mod:`~testbed.estimators.baselines` (running the
baselines a scenario names).
"""
