"""What a worker does for a tune: run one design member with one trial's settings.

The member runs through the sweep's runner (:func:`testbed.sweep.worker.run_cached`: the
observer synthesis cached per worker), and returns only what the objective reads
(:func:`testbed.tune.objective.member_metrics`), so a trial's result is small and JSON-able.
"""

from __future__ import annotations

from observer.exceptions import SynthesisError
from testbed.errors import RunFailedError
from testbed.scenario import Scenario
from testbed.sweep.worker import run_cached
from testbed.tune.objective import member_metrics

__all__ = ["evaluate_all", "evaluate_member"]


def evaluate_member(scenario: Scenario, name: str) -> dict:
    """Run ``scenario`` and return estimator ``name``'s metrics.

    A run that breaks (as a sweep member's would: :func:`testbed.sweep.worker.run_member`)
    is a metrics dict with ``failure`` set, scored as a failed member, not an error of
    the tune.
    """
    try:
        result = run_cached(scenario)
    except (RunFailedError, SynthesisError, ValueError, ArithmeticError) as exc:
        return {"failure": f"the run failed: {' '.join(str(exc).split())}"}
    return member_metrics(result.summary.to_dict(), name)


def evaluate_all(scenario: Scenario, names: list[str]) -> dict[str, dict]:
    """Run ``scenario`` once and return the metrics of each estimator in ``names``."""
    try:
        result = run_cached(scenario)
    except (RunFailedError, SynthesisError, ValueError, ArithmeticError) as exc:
        failure = {"failure": f"the run failed: {' '.join(str(exc).split())}"}
        return {name: failure for name in names}
    summary = result.summary.to_dict()
    return {name: member_metrics(summary, name) for name in names}
