"""What a worker does with one sweep member: run it and return its measured columns.

A worker keeps the observer synthesis of each distinct nominal model and observer setting
(:func:`synthesis_key`) in memory and reuses it for the next member with the same key.
Behind it is the on-disk cache of :mod:`observer.cache` (the run's design and certificate
go through it), shared by every worker and process on the machine: a sweep over
perturbations, faults, noise or seeds solves each LMI once, not once per worker or per
sweep, unless ``--no-cache`` (``TESTBED_NO_CACHE=1``, inherited by the local workers).
The runner is called through :func:`run_cached` alone (``testbed tune`` uses it too).
"""

from __future__ import annotations

import hashlib
import json

from observer.exceptions import SynthesisError
from testbed.errors import RunFailedError
from testbed.run.build import model_options
from testbed.run.pipeline import run_scenario
from testbed.scenario import Scenario
from testbed.sweep.spec import _file_digest
from testbed.sweep.table import summary_row

__all__ = ["run_cached", "run_member", "synthesis_key"]

_SYNTHESES: dict[str, object] = {}


def synthesis_key(scenario: Scenario) -> str:
    """What the observer's gains depend on: the nominal model and the observer settings.

    The nominal model is the model MJCF (path and content) with the options the runner
    builds it with (:func:`testbed.run.build.model_options`: sample time, outputs, fault
    channels, discretisation). The plant (its integrator, step and ``[plant.perturb]``),
    faults, input, noise and seed are not in it.
    """
    mjcf = scenario.model_mjcf_path()
    obs = scenario.observer.model_dump(exclude={"premise", "initial_estimate"})
    content = {"mjcf": str(mjcf), "mjcf_sha256": _file_digest(mjcf),
               **model_options(scenario), "observer": obs}
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


def run_cached(scenario: Scenario, **done):
    """``run_scenario`` with the synthesis and its certificate cached per :func:`synthesis_key`.

    Both depend on the nominal model and the observer settings only, so they are computed
    (or read from the disk cache) for the first member with a key and reused, bit for bit,
    by the next ones. ``done``: other steps the caller already has (``built``, ``trace``:
    see ``run_scenario``).
    """
    key = synthesis_key(scenario)
    cached = _SYNTHESES.get(key)
    if cached is None:
        result = run_scenario(scenario, **done)
        _SYNTHESES[key] = (result.synthesis, result.certificate)
        return result
    synthesis, certificate = cached
    return run_scenario(scenario, synthesis=synthesis, certificate=certificate, **done)


def run_member(scenario: Scenario, keep_record: bool = False) -> tuple[dict, object]:
    """Run one member; its measured columns and, if asked, its record.

    A run that breaks (a :class:`~testbed.errors.RunFailedError`, a solver failure, a
    numerical error) is a failed row with the reason, not an error of the sweep.
    """
    try:
        result = run_cached(scenario)
    except (RunFailedError, SynthesisError, ValueError, ArithmeticError) as exc:
        measured = {"pass": False, "failure": f"the run failed: {' '.join(str(exc).split())}"}
        return measured, None
    measured = summary_row(result.summary.to_dict(), scenario.fault_names)
    return measured, (result.record if keep_record else None)
