"""Step 5 of a run: every estimator through the registry on the record's ``(u_k, y_k)``.

The T-S observer (``ts``, with the run's gains) and the scenario's baselines
(:class:`~testbed.run.build.Built`'s resolved specs) run on the same samples
(:mod:`testbed.estimators.registry`); :func:`estimator_settings` is what the summary
says about each one's settings.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from observer import SynthesisResult
from observer.decomposition import AugmentedModel
from testbed.estimators.base import EstimatorFailure, EstimatorTrace
from testbed.estimators.compiled import numpy_loops
from testbed.estimators.registry import make, run_estimator
from testbed.estimators.setup import estimator_context
from testbed.plant.trace import PlantTrace
from testbed.robot.premise import premise_from_estimate
from testbed.run.build import Built
from testbed.scenario import Scenario

__all__ = [
    "Estimates",
    "estimate",
    "estimator_settings",
]


@dataclass
class Estimates:
    """Step 5 over the record: what the T-S observer estimated, and the baselines.

    Attributes
    ----------
    x1, x2, y_hat, weights : the estimate ``X1h_k`` used at sample k, ``X2h_k``, ``yh_k``
        and the rule weights; NaN throughout when the synthesis found no gains.
    cost_per_sample_us : the observer's measured cost (None without an observer).
    baselines : name -> :class:`testbed.estimators.base.EstimatorTrace`, on the same samples.
    failures : name -> one line: the baselines that broke (raised, wrong shape, no finite
        value); they are not in ``baselines``, and the others ran as if they were absent.
    ts_loop : ``"compiled"`` or ``"numpy"``: the observer's loop (None without an observer).
    """

    x1: np.ndarray
    x2: np.ndarray
    y_hat: np.ndarray
    weights: np.ndarray
    cost_per_sample_us: float | None
    baselines: dict[str, EstimatorTrace]
    failures: dict[str, str] = field(default_factory=dict)
    ts_loop: str | None = None


def estimate(scenario: Scenario, built: Built, aug: AugmentedModel,
             synthesis: SynthesisResult, trace: PlantTrace) -> Estimates:
    """Step 5 over the record: every estimator through the registry on ``(u_k, y_k)``.

    The T-S observer (``ts``, with the run's gains; measured premise: the weights of the
    true link angle) and the baselines, each built from the observer's nominal model
    (``built.context``), never from the perturbed plant, see exactly the same ``u`` and
    ``y``.  A baseline that breaks is isolated (:attr:`Estimates.failures`); the T-S
    observer breaking (:class:`~testbed.estimators.base.EstimatorFailure`) fails the run.
    The estimators run their compiled loops (:mod:`testbed.estimators.compiled`), except
    after a closed loop: its record is re-run with the numpy loops, which give the
    estimates that were fed back bit for bit.
    """
    if scenario.control is not None:  # the record holds what the closed loop fed back
        with numpy_loops():
            return _estimate(scenario, built, aug, synthesis, trace)
    return _estimate(scenario, built, aug, synthesis, trace)


def _estimate(scenario: Scenario, built: Built, aug: AugmentedModel,
              synthesis: SynthesisResult, trace: PlantTrace) -> Estimates:
    """:func:`estimate` with the loops chosen by the caller."""
    context = built.context or estimator_context(scenario, built.params, built.model)
    baselines, failures = _baselines(built, context, trace)
    N = trace.t.size
    if not synthesis.feasible:
        nan = np.full
        return Estimates(nan((N, aug.n1), np.nan), nan((N, aug.Mt.shape[1]), np.nan),
                         nan((N, aug.p), np.nan), nan((N, aug.q), np.nan), None, baselines,
                         failures)
    # measured premise: weights from the true link angle, projected onto the convex set
    # like the estimate's (outside the sector they are not convex)
    weights = (premise_from_estimate(trace.z_true[:, :4], sector_rad=context.sector_rad)
               if scenario.observer.premise == "measured" else None)
    ts = make("ts", context, {"gains": synthesis.gains, "weights": weights}, field="observer")
    cost = run_estimator(ts, trace.u, trace.y, context).cost_per_sample_us
    traj = ts.trajectory  # X1h, X2h, yh and the weights of that run
    return Estimates(traj.x1, traj.x2, traj.y, traj.weights, cost, baselines, failures,
                     ts_loop=ts.loop)


def _baselines(built: Built, context, trace: PlantTrace
               ) -> tuple[dict[str, EstimatorTrace], dict[str, str]]:
    """Every baseline on the record; one that breaks is recorded, not raised."""
    traces, failures = {}, {}
    for spec in built.estimators:
        try:
            est = make(spec.cls, context, spec.settings, field=spec.field)
        except Exception as exc:  # built once at build(): a user's constructor broke now
            failures[spec.name] = (f"estimator {spec.name}: construction raised "
                                   f"{type(exc).__name__}: {exc}")
            continue
        try:
            traces[spec.name] = run_estimator(est, trace.u, trace.y, context)
        except EstimatorFailure as exc:
            failures[spec.name] = str(exc)
    return traces, failures


def estimator_settings(name: str, est: Estimates, built: Built) -> dict:
    """An estimator's settings for the summary: what it reports, else what it was given
    (the T-S observer's are the summary's ``observer``)."""
    if name == "ts":
        return {} if est.ts_loop is None else {"loop": est.ts_loop}
    trace = est.baselines.get(name)
    if trace is None:
        return {}
    given = next((s.settings for s in built.estimators if s.name == name), None)
    settings = trace.settings if trace.settings is not None else (given or None)
    out = {} if settings is None else {"settings": settings}
    if trace.settings_source is not None:
        out["settings_source"] = trace.settings_source
    if trace.loop is not None:
        out["loop"] = trace.loop
    return out
