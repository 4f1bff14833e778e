"""``testbed run``: one scenario, headless; its summary table on stdout.
"""

from __future__ import annotations

import importlib
import sys
import threading
from pathlib import Path
from typing import TYPE_CHECKING

from observer.vocabulary import METHODS  # no cvxpy: --help stays fast
from testbed.cli.common import add_no_cache, load_scenario_arg
from testbed.errors import EXIT_FAIL, EXIT_OK
from testbed.errors import RunFailedError as RunFailed
from testbed.outdir import OutputDirectory, is_previous_run_entry

if TYPE_CHECKING:  # annotations only: the command imports these when it runs
    from observer.synthesis import SynthesisResult
    from testbed.plant.mujoco_plant import FlexibleJointPlant
    from testbed.run.build import Built
    from testbed.run.simulate import Simulation
    from testbed.scenario import Scenario

__all__ = [
    "add_parser",
    "command",
]


def add_parser(sub) -> None:
    run = sub.add_parser("run", help="run a scenario headless; exit 0 pass, 1 fail, 2 bad input")
    run.add_argument("scenario", nargs="?", default=None,
                     help="scenario file or name in scenarios/ (default: paper)")
    run.add_argument("--out", type=Path, default=None,
                     help="output directory (default: runs/<scenario name>/, and "
                     "runs/<name>-<method>-beta<beta>/ for what --method and --beta change)")
    run.add_argument("--method", choices=METHODS, default=None,
                     help="override the scenario's synthesis method")
    run.add_argument("--beta", type=float, default=None, help="override the decay rate")
    run.add_argument("--no-rrd", action="store_true", help="do not write the Rerun recording")
    run.add_argument("--quiet", action="store_true", help="no progress, no summary table")
    add_no_cache(run)


def default_out(name: str, args) -> Path:
    """``runs/<name>``, with a suffix per flag that changes the scenario: ``testbed run
    paper --method l2`` writes ``runs/paper-l2``, never over ``runs/paper``."""
    parts = [name]
    if args.method is not None:
        parts.append(args.method)
    if args.beta is not None:
        parts.append(f"beta{args.beta:g}")
    return Path("runs") / "-".join(parts)


def _fmt(x, spec=".3f"):
    return "n/a" if x is None else format(x, spec)


def _print_summary(summary, out_dir: Path, stream) -> None:
    """The run's verdict, synthesis, every fault event and bounded signal, then timing.

    ``summary`` is a :class:`~testbed.run.summary.RunSummary` (or its ``summary.json`` dict).
    """
    from testbed.run.summary import RunSummary, sector_text

    if not isinstance(summary, RunSummary):
        summary = RunSummary.from_dict(summary, source="run summary")
    syn, w = summary.synthesis, stream.write
    judged = "" if summary.judged_by is None else f", bounds judged on {summary.judged_by}"
    w(f"scenario {summary.scenario}: {'PASS' if summary.passed else 'FAIL'}"
      f" (expected {summary.expect}{judged})\n")
    w(f"  synthesis {syn.method} beta={syn.beta}: "
      f"{'feasible' if syn.feasible else 'INFEASIBLE'}, achieved decay "
      f"{_fmt(syn.achieved_decay, '.4f')}, cond(P) {_fmt(syn.condition_number, '.3g')}\n")
    bounded = {n: s for n, s in summary.signals.items() if s.bound is not None or not s.passed}
    if not syn.feasible:  # the reason first, not after a page of n/a and nan lines
        w(f"  {summary.failure or 'no observer: synthesis infeasible: ' + str(syn.reason)}\n")
        w(f"  FAIL {len(summary.faults)} fault event(s) and {len(bounded)} bounded signal(s)"
          " not evaluated: no observer\n")
    pt = summary.paper_theorem
    if pt is not None:
        w(f"  paper's Theorem (31) at beta={pt.beta:g}: "
          f"{'feasible' if pt.feasible else 'INFEASIBLE'}"
          " (testbed synth --method paper says why)\n")
    for f in summary.faults if syn.feasible else ():
        mark = "ok  " if f.passed else "FAIL"  # f.event: the fault's onset or its end
        w(f"  {mark} {f.name} {f.event:5s} at {f.time_s:6.2f} s: settle "
          f"{_fmt(f.settle_time_s)} s (bound {_fmt(f.settle_bound_s)} s)\n")
    for name, s in bounded.items() if syn.feasible else ():
        mark = "ok  " if s.passed else "FAIL"
        w(f"  {mark} {name}: max error after settling "
          f"{_fmt(s.max_abs_error_after_settling, '.3g')} (bound {_fmt(s.bound, '.3g')})\n")
    if not summary.sector_ok:
        w(f"  FAIL the link angle left the sector |thl| <= {sector_text(summary)} "
          f"(max {summary.max_abs_link_angle:.3f} rad)\n")
    if summary.failure is not None and syn.feasible:
        w(f"  {summary.failure}\n")
    _print_plant_vs_model(summary, w)
    _print_certificate(summary, w)
    _print_estimators(summary, w)
    _print_control(summary, w)
    _print_detection(summary, w)
    t = summary.timing
    w(f"  wall {t.wall_s:.2f} s (synthesis {t.synthesis_s:.2f} s, "
      f"simulation {t.simulate_s:.2f} s) -> {out_dir}\n")


def _print_plant_vs_model(summary, w) -> None:
    """Which parameters differ between the plant MuJoCo simulates and the observer's model."""
    model, plant = summary.model, summary.plant
    if model is None:
        return
    from testbed.run.summary import mismatched_parameters, plant_effects

    differ, effects = mismatched_parameters(model), plant_effects(plant)
    if not (differ or effects):
        w("  plant = model: the observer's model has the plant's parameters\n")
        return
    parts = [f"{k} {'+' if v >= 0 else ''}{100 * v:.1f} %" if v is not None
             else f"{k} {plant.parameters[k]:g} (model 0)" for k, v in differ.items()]
    parts += [f"{k} {v}" for k, v in effects.items()]
    w(f"  plant != model: {', '.join(parts)}\n")


def _print_certificate(summary, w) -> None:
    """What is proven for these gains with the premise from the estimate."""
    c = summary.certificate
    if c is None:
        return
    if not c.certified:
        w(f"  certificate: none on |thl|, |thl_hat| <= {c.region_rad:.3f} rad ({c.reason})\n")
        return
    where = ("the whole run stayed inside" if c.left_region_at_s is None
             else f"left at t = {c.left_region_at_s:.3f} s")
    scope = ("" if c.plant_matches_model is not False
             else " (a proof about the model: this plant is not the model)")
    w(f"  certificate: decay {c.decay:.4f} proven on |thl|, |thl_hat| <= {c.region_rad:.3f} "
      f"rad (mean value); {where}{scope}\n")


def _print_estimators(summary, w) -> None:
    """The T-S observer beside the baselines: settle, steady error, peak transient, cost."""
    from testbed.report.estimators import cross_peak

    est = summary.estimators or {}
    numpy = [name for name, e in est.items() if e.loop == "numpy"]
    if len(est) < 2:
        _print_numpy_loops(numpy, w)
        return
    faults = [n for n in summary.signals if n in ("fa", "fs")]
    # "peak x": the largest error in this fault's estimate after a change of ANOTHER fault
    # (cross-coupling); its own changes always give at least the step (a prediction).
    width = max(9, *(len(name) for name in est))
    w(f"  {'estimator':{width}s} {'slowest settle':>14s} "
      + " ".join(f"{n + ' after settle':>15s} {n + ' peak x':>9s}" for n in faults)
      + f" {'us/sample':>10s}\n")
    for name, e in est.items():
        cells = " ".join(f"{_fmt(e.signals[n]['max_abs_error_after_settling'], '.3g'):>15s} "
                         f"{_fmt(cross_peak(e, n), '.3g'):>9s}" for n in faults)
        w(f"  {name:{width}s} {_fmt(e.slowest_settle_s, '.3f') + ' s':>14s} {cells} "
          f"{_fmt(e.cost_per_sample_us, '.2g'):>10s}\n")
    _print_numpy_loops(numpy, w)


def _print_numpy_loops(names: list[str], w) -> None:
    """The estimators that ran their numpy loops, and why they may have (slower: a closed
    loop re-runs so on purpose)."""
    if names:
        w(f"  numpy loops: {', '.join(names)} (not the compiled ones: a closed loop, "
          "TESTBED_LOOPS=numpy or no compiled extension; docs/estimators.md)\n")


def _prefetch(module: str) -> None:
    """Import ``module`` in a background thread: the recording's libraries (Rerun, pyarrow)
    load while MuJoCo steps the plant without the GIL.  A failure is left to the command's
    own import of the module, which raises it in its own words."""

    def load() -> None:
        try:
            importlib.import_module(module)
        except Exception:  # raised again, in its own words, by the command's import
            pass

    threading.Thread(target=load, name=f"import {module}", daemon=True).start()


def _loop_line(name: str, run) -> str:
    return (f"{name}: tracking RMSE {run.tracking_rmse_rad:.3g} rad, max "
            f"{run.tracking_max_abs_rad:.3g} rad, max |u| {run.effort_max_abs_v:.3g} V at "
            f"{run.effort_max_time_s:.2f} s")


def _print_control(summary, w) -> None:
    """The closed loops of a ``[control]`` run: tracking and effort, per fault window."""
    c = summary.control
    if c is None:
        return
    loop = "an estimator in the loop" if c.interleaved else "no estimator in the loop"
    w(f"  control, accommodated with {c.accommodate} ({loop}): {_loop_line('', c)[2:]}\n")
    for win in c.windows:
        ratios = ", ".join(f"x{_fmt(v, '.3g')} of {k}" for k, v in (win.rmse_ratio or {}).items())
        w(f"    {win.name} window [{win.start_s:g}, {win.end_s:g}) s: RMSE "
          f"{win.tracking_rmse_rad:.3g} rad{' (' + ratios + ')' if ratios else ''}, max |u| "
          f"{win.effort_max_abs_v:.3g} V\n")
    for name, run in c.compare.items():
        w(f"    compared {_loop_line(name, run)}\n")
    for b in c.bounds:
        w(f"  {'ok  ' if b.passed else 'FAIL'} bounds.{b.name}: {_fmt(b.value, '.4g')} "
          f"(bound {b.bound:.4g})\n")


def _print_detection(summary, w) -> None:
    """Per estimator: detected episodes, false alarms, each onset's delay (docs/diagnosis.md)."""
    det = summary.detection
    if det is None:
        return
    verdict = "" if det.passed is None else (" (bounds held)" if det.passed
                                              else f" FAIL {det.failure}")
    w(f"  detection: {det.statistic}, persistence {det.persistence}, thresholds "
      f"{det.thresholds_file or 'from the scenario'}{verdict}\n")
    for name, e in (summary.estimators or {}).items():
        d = e.detection
        if d is None:
            continue
        delays = ", ".join("missed" if ev.delay_s is None else f"{1e3 * ev.delay_s:.0f}"
                           for ev in d.events)
        w(f"  {name:9s} detected {d.detected}/{len(d.events)}, isolated {d.isolated}, "
          f"false alarms {d.false_alarms} in {d.fault_free_s:.0f} s"
          + (f"; delays ms: {delays}" if delays else "") + "\n")


def _start(scenario: Scenario, progress: bool, record: bool
           ) -> tuple[FlexibleJointPlant, Simulation | None]:
    """The plant and its :class:`~testbed.run.simulate.Simulation`, started before the
    heavy imports (the estimators, the LMI code, Rerun in a thread of its own when
    ``record``): MuJoCo steps without the GIL while they load.  No simulation for a
    ``[control]`` run (its loop needs the gains)."""
    from testbed.run.simulate import Simulation, open_plant

    plant = open_plant(scenario)
    simulation = None if scenario.control is not None else Simulation(scenario, plant,
                                                                      progress=progress)
    if record:
        _prefetch("testbed.recording.log")
    return plant, simulation


def _built(scenario: Scenario, plant: FlexibleJointPlant, simulation: Simulation | None
           ) -> tuple[Built, SynthesisResult]:
    """:func:`~testbed.run.build.build` on the started plant (everything that can fail on
    bad input: nothing is written yet) and the paper's theorem's check; on an error the
    simulation is let finish first."""
    from testbed.run.build import build, paper_theorem_check

    try:
        built = build(scenario, plant)
        return built, paper_theorem_check(scenario, built.model)
    except BaseException:
        if simulation is not None:
            simulation.wait()
        raise


def command(args) -> int:
    scenario = load_scenario_arg(args.scenario, args.method, args.beta)
    out_dir = args.out if args.out is not None else default_out(scenario.name, args)
    output = OutputDirectory(out_dir, "--out", is_previous_run_entry)
    progress = not args.quiet and sys.stderr.isatty()
    plant, simulation = _start(scenario, progress, not args.no_rrd)
    built, paper_theorem = _built(scenario, plant, simulation)
    from testbed.run.pipeline import run_scenario

    try:
        result = run_scenario(scenario, progress=progress, built=built, simulation=simulation,
                              paper_theorem=paper_theorem)
    except (ValueError, ArithmeticError) as exc:  # the run itself broke: not bad input
        raise RunFailed(f"{scenario.name}: the run failed: {exc}") from None
    with output as tmp:  # a temporary sibling, moved into place once everything is written
        result.record.save_npz(tmp / "record.npz")
        if not args.no_rrd:
            from testbed.recording.log import write_recording
            from testbed.report.sections import fault_units, summary_lines

            rrd = tmp / f"{scenario.name}.rrd"
            sections = summary_lines(result.summary, fault_units(result.record))
            write_recording(result.record, rrd, mjcf_path=scenario.mjcf_path(),
                            sections=sections)
            result.summary.recording = str(out_dir / rrd.name)
        with open(tmp / "summary.json", "w") as fh:
            fh.write(result.summary.to_json())
    if not args.quiet:
        _print_summary(result.summary, out_dir, sys.stdout)
    for message in (result.summary.estimator_failures or {}).values():
        sys.stderr.write(f"testbed run: {scenario.name}: {message}\n")  # one line each
    return EXIT_OK if result.summary.passed else EXIT_FAIL
