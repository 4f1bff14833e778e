"""What a worker does for a tune: run one design member with one trial's settings.

The member runs through the sweep's runner (:func:`testbed.sweep.worker.run_cached`: the
observer synthesis cached per worker), and returns only what the objective reads
(:func:`testbed.tune.objective.member_metrics`), so a trial's result is small and JSON-able.

A tune scores many settings of one estimator on the same members, and the estimators
never act on the plant (they run on the sampled ``u`` and ``y`` after the loop), so a
worker also keeps each member's simulated plant trace (:func:`plant_key`: the scenario
without the fields that only concern the estimators) and reuses it: trial ``n`` of every
estimator sees exactly the samples of trial 0, bit for bit (the run is still built anew:
its estimators and their settings are part of what it builds). A scenario with
``[control]`` (a closed loop on the estimates: its plant depends on them) is simulated
for every run. Extend :data:`ESTIMATOR_FIELDS` only with fields that leave the plant's
trajectory unchanged.
"""

from __future__ import annotations

import hashlib
import json
import time

from observer.exceptions import SynthesisError
from testbed.errors import RunFailedError
from testbed.scenario import Scenario
from testbed.sweep.spec import _file_digest
from testbed.sweep.worker import run_cached
from testbed.tune.objective import member_metrics

__all__ = ["ESTIMATOR_FIELDS", "evaluate_all", "evaluate_member", "plant_key"]

#: Scenario fields that never change the simulated plant: what runs on its samples, how
#: it is scored, and the labels.
ESTIMATOR_FIELDS = {"path", "name", "description", "expect", "expect_reason", "observer",
                    "baselines", "estimator_settings", "bounds"}
_MAX_CACHED = 64
_TRACES: dict[str, object] = {}


def _digest(content: object) -> str:
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


def plant_key(scenario: Scenario) -> str:
    """What the simulated trace depends on: the scenario less :data:`ESTIMATOR_FIELDS`,
    and the plant MJCF's content."""
    return _digest({"scenario": scenario.model_dump(mode="json", exclude=ESTIMATOR_FIELDS),
                    "mjcf": _file_digest(scenario.mjcf_path())})


def _remember(cache: dict, key: str, value: object) -> object:
    if len(cache) >= _MAX_CACHED:
        cache.clear()
    cache[key] = value
    return value


def _run(scenario: Scenario):
    """``run_cached`` on this worker's simulated trace of the member (simulated once)."""
    from testbed.run.build import build
    from testbed.run.simulate import simulate

    if scenario.control is not None:  # a closed loop on the estimates: no shared trace
        return run_cached(scenario)
    built, key = build(scenario), plant_key(scenario)
    trace = _TRACES.get(key) or _remember(_TRACES, key, simulate(scenario, built.plant))
    return run_cached(scenario, built=built, trace=trace)


def evaluate_member(scenario: Scenario, name: str) -> dict:
    """Run ``scenario`` and return estimator ``name``'s metrics.

    A run that breaks (as a sweep member's would: :func:`testbed.sweep.worker.run_member`)
    is a metrics dict with ``failure`` set, scored as a failed member, not an error of
    the tune.
    """
    return evaluate_all(scenario, [name])[name]


def evaluate_all(scenario: Scenario, names: list[str]) -> dict[str, dict]:
    """Run ``scenario`` once and return the metrics of each estimator in ``names``, each
    with ``cpu_s``: the CPU time of the run in this worker (for the cost figures; never in
    the objective)."""
    cpu0 = time.process_time()
    try:
        result = _run(scenario)
    except (RunFailedError, SynthesisError, ValueError, ArithmeticError) as exc:
        out = {name: {"failure": f"the run failed: {' '.join(str(exc).split())}"}
               for name in names}
    else:
        summary = result.summary.to_dict()
        out = {name: member_metrics(summary, name) for name in names}
    cpu_s = time.process_time() - cpu0
    return {name: {**metrics, "cpu_s": cpu_s} for name, metrics in out.items()}
