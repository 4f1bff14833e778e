"""``testbed tune``: one tuning protocol for every estimator (issue 15, part 2).

:mod:`~testbed.tune.spec` (the tune file), :mod:`~testbed.tune.space` (each estimator's
search space and a member run with a trial's settings), :mod:`~testbed.tune.objective`
(the objective, a pure function of the summary metrics), :mod:`~testbed.tune.run` (the
Optuna studies on the sweep executors, resumable), :mod:`~testbed.tune.output` (settings
files with provenance, ``tune.md``, the plot). Optuna is imported only when a tune runs.
"""

from testbed.tune.spec import TuneSpec, load_tune

__all__ = ["TuneSpec", "load_tune"]
