"""Command line: ``testbed run | sweep | synth | certify | list | report`` (also ``python -m
testbed``).

Exit codes: 0 success (run: every bound holds; synth: feasible), 1 a bound failed or the
LMI is infeasible, 2 bad input (one line on stderr, nothing written).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tomllib
from pathlib import Path

import numpy as np

from observer.vocabulary import METHODS, RELAXATIONS  # no cvxpy: --help stays fast
from testbed.errors import EXIT_BAD_INPUT, EXIT_FAIL, EXIT_OK, TestbedError, exit_code
from testbed.errors import BadInputError as BadInput
from testbed.errors import RunFailedError as RunFailed
from testbed.outdir import OutputDirectory, is_previous_report_entry, is_previous_run_entry

__all__ = ["main"]


class _OneLineParser(argparse.ArgumentParser):
    """argparse with its errors on one line (no usage block), exit 2."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {' '.join(message.split())} "
                                  f"(see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    p = _OneLineParser(
        prog="testbed",
        description="MuJoCo-in-the-loop validation of fuzzy fault-estimation observers "
        "for discrete-time T-S singular models.",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_OneLineParser)
    for add in (_add_run, _add_synth, _add_certify, _add_sweep, _add_report):
        add(sub)
    return p


def _add_run(sub) -> None:
    run = sub.add_parser("run", help="run a scenario headless; exit 0 pass, 1 fail, 2 bad input")
    run.add_argument("scenario", nargs="?", default=None,
                     help="scenario file or name in scenarios/ (default: paper)")
    run.add_argument("--out", type=Path, default=None,
                     help="output directory (default: runs/<scenario name>/)")
    run.add_argument("--method", choices=METHODS, default=None,
                     help="override the scenario's synthesis method")
    run.add_argument("--beta", type=float, default=None, help="override the decay rate")
    run.add_argument("--no-rrd", action="store_true", help="do not write the Rerun recording")
    run.add_argument("--quiet", action="store_true", help="no progress, no summary table")


def _add_synth(sub) -> None:
    syn = sub.add_parser("synth", help="print the LMI synthesis result as JSON")
    syn.add_argument("scenario", nargs="?", default=None,
                     help="scenario file or name in scenarios/ (default: paper)")
    syn.add_argument("--method", choices=METHODS, default=None,
                     help="LMI family (default: the scenario's; docs/method.md section 7)")
    syn.add_argument("--beta", type=float, default=None,
                     help="decay rate in (0, 1) (default: the scenario's; 0.5 for paper)")
    syn.add_argument("--relaxation", choices=RELAXATIONS, default=None,
                     help="sum relaxation over the rule pairs (default: the scenario's)")
    syn.add_argument("--model", type=Path, default=None,
                     help="your own descriptor T-S model (.toml or .npz, see observer/io.py) "
                     "instead of the scenario's robot")
    syn.add_argument("--lipschitz-constant", type=float, default=None,
                     help="ell for --method lipschitz with --model")
    syn.add_argument("--region-rad", type=float, default=None,
                     help="region |thl|, |thl_hat| <= R (rad) of the meanvalue design and the "
                     "certificate (default: the scenario's observer.region_rad)")


def _add_certify(sub) -> None:
    cer = sub.add_parser("certify", help="certified decay and region of gains, as JSON")
    cer.add_argument("scenario", nargs="?", default=None,
                     help="scenario file or name in scenarios/ (default: paper)")
    cer.add_argument("--gains", type=Path, default=None,
                     help="JSON from 'testbed synth' (key gains) or .npy (q, n1, p); "
                     "default: the scenario's design")
    cer.add_argument("--region-rad", type=float, default=None,
                     help="region (rad) of the design and of the best-decay search "
                     "(default: the scenario's observer.region_rad)")
    cer.add_argument("--beta", type=float, default=None,
                     help="decay of the largest-region search (default: the scenario's)")
    sub.add_parser("list", help="the scenarios, one line each")


def _add_sweep(sub) -> None:
    swp = sub.add_parser("sweep", help="run every member of a sweep file; exit 0 when each "
                         "meets its expectation, 1 when not, 2 bad input")
    swp.add_argument("sweep", type=Path, help="sweep file (see scenarios/sweeps/)")
    swp.add_argument("--out", type=Path, default=None,
                     help="output directory, resumed if it exists (default: runs/sweeps/<name>/)")
    swp.add_argument("--workers", type=int, default=None, help="parallel members (default: CPUs)")
    swp.add_argument("--executor", choices=["local", "dask", "ray"], default="local",
                     help="where members run (default: a local process pool)")
    swp.add_argument("--address", default=None,
                     help="dask scheduler (tcp://...) or ray cluster (auto); default: local")
    swp.add_argument("--rrd", action="store_true", help="keep each member's Rerun recording")
    swp.add_argument("--quiet", action="store_true", help="no progress bar, no summary line")


def _add_report(sub) -> None:
    rep = sub.add_parser("report", help="write report.md with figures from run directories")
    rep.add_argument("runs", nargs="*", type=Path,
                     help="run directories (default: every directory in runs/)")
    rep.add_argument("--out", type=Path, default=None, help="report directory")


def _load(scenario_arg, method=None, beta=None, relaxation=None, region_rad=None):
    import math

    from testbed.scenario import load_scenario

    obs = {}
    if method is not None:
        obs["method"] = method
    if beta is not None:
        if not 0 < beta < 1:  # the flag's fault, not the scenario file's
            raise BadInput(f"--beta: the decay rate must lie in (0, 1), got {beta}")
        obs["beta"] = beta
    if relaxation is not None:
        obs["relaxation"] = relaxation
    if region_rad is not None:
        if not 0 < region_rad <= math.pi:  # the flag's fault, not the scenario file's
            raise BadInput(f"--region-rad: the region must lie in (0, pi], got {region_rad}")
        obs["region_rad"] = region_rad
    try:
        return load_scenario(scenario_arg, **({"observer": obs} if obs else {}))
    except BadInput as exc:
        if method == "robust" and "robust_scale" in str(exc):  # the flag's fault
            raise BadInput("--method robust: the scenario has no observer.robust_scale "
                           "(the parameter box the gains must tolerate)") from None
        raise


def _synth_own_model(args) -> int:
    from observer import (
        augmented_model,
        check_assumptions,
        load_mean_value_vertices,
        load_model,
        synthesize,
    )
    from testbed.runner import x1_names

    if args.scenario is not None:
        raise BadInput("synth: give either a SCENARIO or --model, not both")
    model = load_model(args.model)
    beta = args.beta if args.beta is not None else (0.5 if args.method == "paper" else 0.9)
    aug = augmented_model(model)
    vertices = None
    if args.method == "meanvalue":
        vertices = load_mean_value_vertices(args.model, aug.n1)
        if vertices is None:
            raise BadInput(f"{args.model}: method 'meanvalue' needs the key "
                           "mean_value_vertices (see observer/io.py)")
    result = synthesize(aug, method=args.method or "decay", beta=beta,
                        relaxation=args.relaxation or "none",
                        lipschitz_constant=args.lipschitz_constant, vertices=vertices)
    d = result.to_dict()
    d["model"] = str(args.model)
    d["assumptions"] = check_assumptions(model).to_dict()
    d["gain_rows"] = x1_names(model)
    d["gain_columns"] = list(model.output_names)
    json.dump(d, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return EXIT_OK if result.feasible else EXIT_FAIL


def _cmd_synth(args) -> int:
    from testbed.runner import build, design_observer, x1_names

    if args.model is not None:
        return _synth_own_model(args)
    beta = args.beta
    if args.method == "paper" and beta is None:
        beta = 0.5  # the decay rate the paper states for its Theorem
    scenario = _load(args.scenario, args.method, beta, args.relaxation, args.region_rad)
    model = build(scenario).model
    result = design_observer(scenario, model)
    d = result.to_dict()
    d["scenario"] = scenario.name
    d["gain_rows"] = x1_names(model)
    d["gain_columns"] = list(model.output_names)
    json.dump(d, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return EXIT_OK if result.feasible else EXIT_FAIL


def _read_gains(path: Path, shape: tuple[int, ...]) -> np.ndarray:
    try:
        raw = np.load(path) if path.suffix == ".npy" else json.loads(path.read_text())["gains"]
        gains = np.asarray(raw, dtype=float)
    except OSError as exc:
        raise BadInput(f"--gains: {path}: cannot read: {exc.strerror or exc}") from None
    except (KeyError, TypeError, ValueError) as exc:
        raise BadInput(f"--gains: {path}: no gains array ({exc})") from None
    if gains.shape != shape:
        raise BadInput(f"--gains: {path}: gains need shape {shape}, got {gains.shape}")
    return gains


def _cmd_certify(args) -> int:
    from observer import augmented_model
    from testbed.robot_certificates import certificate_summary
    from testbed.runner import build, design_observer

    scenario = _load(args.scenario, region_rad=args.region_rad)
    model = build(scenario).model
    aug = augmented_model(model)
    if args.gains is not None:
        gains, source = _read_gains(args.gains, (aug.q, aug.n1, aug.p)), str(args.gains)
    else:
        design = design_observer(scenario, model)
        if not design.feasible:
            raise RunFailed(f"certify: the scenario's design is infeasible: {design.reason}")
        gains, source = design.gains, f"design {design.method} beta={design.beta:g}"
    region = scenario.observer.region_rad
    beta = scenario.observer.beta if args.beta is None else args.beta
    d = {"scenario": scenario.name, "gains": source,
         **certificate_summary(aug, gains, region_rad=region, beta=beta,
                               margin=scenario.observer.margin)}
    json.dump(d, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return EXIT_OK if d["decay_on_region"]["certified"] else EXIT_FAIL


def _fmt(x, spec=".3f"):
    return "n/a" if x is None else format(x, spec)


def _print_summary(summary, out_dir: Path, stream) -> None:
    """The run's verdict, synthesis, every fault event and bounded signal, then timing.

    ``summary`` is a :class:`~testbed.summary.RunSummary` (or its ``summary.json`` dict).
    """
    from testbed.summary import RunSummary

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
        w(f"  FAIL the link angle left the sector |thl| <= pi "
          f"(max {summary.max_abs_link_angle:.3f} rad)\n")
    if summary.failure is not None and syn.feasible:
        w(f"  {summary.failure}\n")
    _print_plant_vs_model(summary, w)
    _print_certificate(summary, w)
    _print_estimators(summary, w)
    t = summary.timing
    w(f"  wall {t.wall_s:.2f} s (synthesis {t.synthesis_s:.2f} s, "
      f"simulation {t.simulate_s:.2f} s) -> {out_dir}\n")


def _print_plant_vs_model(summary, w) -> None:
    """Which parameters differ between the plant MuJoCo simulates and the observer's model."""
    model, plant = summary.model, summary.plant
    if model is None:
        return
    from testbed.summary import mismatched_parameters, plant_effects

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
    if len(est) < 2:
        return
    faults = [n for n in summary.signals if n in ("fa", "fs")]
    # "peak x": the largest error in this fault's estimate after a change of ANOTHER fault
    # (cross-coupling); its own changes always give at least the step (a prediction).
    w(f"  {'estimator':9s} {'slowest settle':>14s} "
      + " ".join(f"{n + ' after settle':>15s} {n + ' peak x':>9s}" for n in faults)
      + f" {'us/sample':>10s}\n")
    for name, e in est.items():
        cells = " ".join(f"{_fmt(e.signals[n]['max_abs_error_after_settling'], '.3g'):>15s} "
                         f"{_fmt(cross_peak(e, n), '.3g'):>9s}" for n in faults)
        w(f"  {name:9s} {_fmt(e.slowest_settle_s, '.3f') + ' s':>14s} {cells} "
          f"{_fmt(e.cost_per_sample_us, '.0f'):>10s}\n")


def _cmd_run(args) -> int:
    from testbed.runner import build, paper_theorem_check, run_scenario

    scenario = _load(args.scenario, args.method, args.beta)
    out_dir = args.out if args.out is not None else Path("runs") / scenario.name
    output = OutputDirectory(out_dir, "--out", is_previous_run_entry)
    # Build everything that can fail on bad input before anything is written.
    built = build(scenario)
    try:
        result = run_scenario(scenario, progress=not args.quiet and sys.stderr.isatty(),
                              built=built,
                              paper_theorem=paper_theorem_check(scenario, built.model))
    except (ValueError, ArithmeticError) as exc:  # the run itself broke: not bad input
        raise RunFailed(f"{scenario.name}: the run failed: {exc}") from None
    with output as tmp:  # a temporary sibling, moved into place once everything is written
        result.record.save_npz(tmp / "record.npz")
        if not args.no_rrd:
            from testbed.recording import write_recording

            rrd = tmp / f"{scenario.name}.rrd"
            write_recording(result.record, rrd, mjcf_path=scenario.mjcf_path(),
                            summary=result.summary.to_dict())
            result.summary.recording = str(out_dir / rrd.name)
        with open(tmp / "summary.json", "w") as fh:
            fh.write(result.summary.to_json())
    if not args.quiet:
        _print_summary(result.summary, out_dir, sys.stdout)
    return EXIT_OK if result.summary.passed else EXIT_FAIL


def _cmd_list(args) -> int:
    from testbed.scenario import ScenarioError, list_scenarios, load_scenario

    for path in list_scenarios():
        try:
            s = load_scenario(path)
            print(f"{s.name:22s} expect {s.expect:4s}  {s.description}")
        except ScenarioError as exc:
            print(f"{path.stem:22s} INVALID     {exc}")
    return EXIT_OK


def _cmd_report(args) -> int:
    from testbed.report import write_report

    runs = list(args.runs)
    if not runs:
        root = Path("runs")
        runs = sorted(p for p in root.iterdir() if (p / "summary.json").is_file()) \
            if root.is_dir() else []
        if not runs:
            raise BadInput("report: no run directories given and none found in runs/ "
                           "(run `testbed run` first)")
    out = args.out if args.out is not None else (Path("runs") / "report")
    output = OutputDirectory(out, "--out", is_previous_report_entry)
    with output as tmp:  # a sibling of `out`: the report's relative links stay right
        write_report(runs, tmp)
    print(out / "report.md")
    return EXIT_OK


def _cmd_sweep(args) -> int:
    from testbed.sweep import load_sweep
    from testbed.sweep_run import run_sweep

    sweep = load_sweep(args.sweep)  # every member validated: a bad one is exit 2 here
    out = args.out if args.out is not None else Path("runs") / "sweeps" / sweep.name
    outcome = run_sweep(sweep, out, executor=args.executor, workers=args.workers,
                        address=args.address, keep_rrd=args.rrd, progress=not args.quiet)
    if not args.quiet:
        met = sum(r["meets_expectation"] for r in outcome.rows)
        print(f"sweep {sweep.name}: {len(outcome.rows)} members ({outcome.resumed} resumed), "
              f"{len(outcome.rows) - outcome.failed} passed, {met} met their expectation "
              f"-> {out}")
    return outcome.exit_code


def _one_line(exc: BaseException) -> str:
    """The message on one line (MuJoCo's XML errors span several)."""
    return " ".join(str(exc).split())


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``testbed`` console script."""
    args = _parser().parse_args(argv)
    _quiet_libraries()
    commands = {"run": _cmd_run, "sweep": _cmd_sweep, "synth": _cmd_synth,
                "certify": _cmd_certify, "list": _cmd_list, "report": _cmd_report}
    try:
        return commands[args.command](args)
    except KeyboardInterrupt:
        print(f"testbed {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `testbed list | head`: the reader left, nothing is wrong
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
    except Exception as exc:  # every error becomes one line; its type picks the exit code
        code, label = _classify(exc)
        if code is None:
            raise
        print(f"testbed {args.command}: {label}{_one_line(exc)}", file=sys.stderr)
        return code


def _quiet_libraries() -> None:
    """Keep stderr to the one line a command owes: what the libraries would print there is
    reported in the summary instead (MuJoCo's warnings in ``mujoco_warnings``, a run that
    blew up in ``failure``), and nothing is written to the working directory (MuJoCo's
    default warning handler appends to ``MUJOCO_LOG.TXT``)."""
    import logging
    import warnings

    from testbed.plant import keep_mujoco_warnings_in_the_counters

    warnings.filterwarnings("ignore", category=RuntimeWarning)
    logging.getLogger("cvxpy").setLevel(logging.ERROR)
    keep_mujoco_warnings_in_the_counters()


def _classify(exc: BaseException) -> tuple[int | None, str]:
    """``(exit code, message prefix)`` of an exception, by its type; ``None``: a bug."""
    from observer.exceptions import DivergenceError, ObserverError, SynthesisError

    if isinstance(exc, RunFailed):
        return exit_code(exc), ""
    if isinstance(exc, SynthesisError):
        return EXIT_FAIL, "solver failure: "
    if isinstance(exc, DivergenceError):
        return EXIT_FAIL, "the estimate diverged: "
    if isinstance(exc, TestbedError):  # each testbed error states its exit code
        return exit_code(exc), "error: "
    if isinstance(exc, ObserverError | OSError | tomllib.TOMLDecodeError):
        return EXIT_BAD_INPUT, "error: "
    return None, ""


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
