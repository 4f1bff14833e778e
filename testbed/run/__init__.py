"""One closed-loop run: build, simulate, estimate, metrics, verdict, summary and record.

:mod:`~testbed.run.build`, :mod:`~testbed.run.simulate` and :mod:`~testbed.run.pipeline`
(:func:`~testbed.run.pipeline.run_scenario`, the whole run), :mod:`~testbed.run.metrics`,
:mod:`~testbed.run.summary` (``summary.json``) and :mod:`~testbed.run.record`
(``record.npz``).
"""
