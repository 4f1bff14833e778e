"""The closed loops of a ``[control]`` scenario, for :func:`testbed.run.pipeline.run_scenario`.

:func:`control_runs` runs the accommodated loop and every compared one
(``control.compare``) on the same plant, seed and schedule, and returns the accommodated
loop as the run's :class:`~testbed.plant.trace.PlantTrace` (what the estimators and the
record read), its metrics beside the compared loops' (the summary's ``control``), and
each loop's signals for the record (:attr:`ControlOutcome.signals`).
"""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING, TypeVar

import numpy as np

from observer import SynthesisResult
from testbed.control.summary import ControlSummary
from testbed.errors import RunFailedError
from testbed.estimators.registry import estimator_name, make
from testbed.plant.trace import PlantTrace
from testbed.run.build import Built
from testbed.scenario import Scenario
from testbed.scenario.control import ACCOMMODATE_NONE, ACCOMMODATE_TRUE

if TYPE_CHECKING:  # the loop's modules: imported when a [control] scenario runs them
    from testbed.control.closed_loop import LoopTrace
    from testbed.control.feedback import FaultFeedback

__all__ = [
    "ControlOutcome",
    "ControlSummary",
    "control_runs",
    "with_control",
]

_V = TypeVar("_V")

@dataclass
class ControlOutcome:
    """The closed loops of a run.

    Attributes
    ----------
    trace : PlantTrace
        The accommodated loop, as the run's plant trace.
    summary : ControlSummary
        The summary's ``control`` section.
    signals : dict
        ``accommodate value -> {signal: (N,) array}`` for
        :data:`~testbed.run.record.CONTROL_SIGNALS`, the
        accommodated loop first.
    estimates : (N, 4 + nf) or None
        The in-loop estimator's ``x_{k|k-1}`` rows of the accommodated loop.
    """

    trace: PlantTrace
    summary: ControlSummary
    signals: dict[str, dict[str, np.ndarray]]
    estimates: np.ndarray | None


def _feedback(name: str, scenario: Scenario, built: Built,
              synthesis: SynthesisResult) -> FaultFeedback:
    """The source of ``(fa_hat, fs_hat)`` that ``accommodate = name`` asks for.

    An estimator is built by the registry on the run's context (the nominal model); the
    T-S observer with the run's gains.
    """
    from testbed.control.feedback import EstimatorFeedback, InjectedFaults, NoFeedback

    if name == ACCOMMODATE_NONE:
        return NoFeedback()
    if name == ACCOMMODATE_TRUE:
        return InjectedFaults()
    spec = built.feedback[name]
    settings = spec.settings
    if estimator_name(spec.cls) == "ts":
        if not synthesis.feasible:
            raise RunFailedError(f"{scenario.name}: {spec.field} = {name!r}: no observer "
                                 f"(synthesis infeasible: {synthesis.reason})")
        settings = {"gains": synthesis.gains}
    estimator = make(spec.cls, built.context, settings, field=spec.field)
    return EstimatorFeedback(estimator, scenario.n_samples, name=name)


def _loop(name: str, scenario: Scenario, built: Built, synthesis: SynthesisResult
          ) -> LoopTrace:
    """One closed loop; an estimate that overflows is a failed run, named."""
    from testbed.control.closed_loop import closed_loop  # the law and the feedback with it

    feedback = _feedback(name, scenario, built, synthesis)
    try:
        return closed_loop(scenario, built.plant, built.params, feedback)
    except (ValueError, ArithmeticError) as exc:
        raise RunFailedError(f"{scenario.name}: the closed loop with control.accommodate = "
                             f"{name!r} diverged: {exc}") from None


def _signals(loop: LoopTrace) -> dict[str, np.ndarray]:
    link = loop.z_true[:, 1]
    return {"reference": loop.reference, "link_measured": loop.link_measured,
            "link_true": link.copy(), "u": loop.u[:, 0].copy(), "u_cmd": loop.u_cmd}


def with_control(verdict: _V, control: ControlOutcome | None) -> _V:
    """The run's verdict (``passed``, ``failure``) failed too when a control bound fails."""
    if control is None or control.summary.passed:
        return verdict
    return replace(verdict, passed=False, failure=verdict.failure or control.summary.failure)


def control_runs(scenario: Scenario, built: Built, synthesis: SynthesisResult
                 ) -> ControlOutcome:
    """Every closed loop of ``scenario.control`` (the accommodated one first).

    Raises
    ------
    RunFailedError
        A loop diverged, or an estimator cannot feed back (no observer).
    """
    from testbed.control.metrics import control_summary, run_metrics

    cfg = scenario.control
    loops = {name: _loop(name, scenario, built, synthesis) for name in cfg.runs}
    windows = loops[cfg.accommodate].faults.windows
    metrics = {name: run_metrics(name, loop.t, loop.z_true[:, 1], loop.reference, loop.u,
                                 windows, interleaved=loop.interleaved)
               for name, loop in loops.items()}
    main = loops[cfg.accommodate]
    trace = PlantTrace(**{f.name: getattr(main, f.name) for f in fields(PlantTrace)})
    return ControlOutcome(
        trace=trace,
        summary=control_summary(cfg, scenario.sampling.sensor_fault_output, metrics,
                                scenario.bounds),
        signals={name: _signals(loop) for name, loop in loops.items()},
        estimates=main.estimates)
