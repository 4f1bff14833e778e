"""Command line: ``testbed run | synth | certify | list | report`` (also ``python -m testbed``).

Exit codes: 0 success (run: every bound holds; synth: feasible), 1 a bound failed or the
LMI is infeasible, 2 bad input (one line on stderr, nothing written).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import tomllib

from observer.vocabulary import METHODS, RELAXATIONS  # no cvxpy: --help stays fast

__all__ = ["main"]

EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT = 0, 1, 2


class BadInput(Exception):
    """Raised for user errors; main() prints it as one line and exits with 2."""


class RunFailed(Exception):
    """The simulation or the observer broke during a run; main() exits with 1."""


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="testbed",
        description="MuJoCo-in-the-loop validation of fuzzy fault-estimation observers "
        "for discrete-time T-S singular models.",
    )
    sub = p.add_subparsers(dest="command", required=True)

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

    syn = sub.add_parser("synth", help="print the LMI synthesis result as JSON")
    syn.add_argument("scenario", nargs="?", default=None)
    syn.add_argument("--method", choices=METHODS, default=None)
    syn.add_argument("--beta", type=float, default=None)
    syn.add_argument("--relaxation", choices=RELAXATIONS, default=None)
    syn.add_argument("--model", type=Path, default=None,
                     help="your own descriptor T-S model (.toml or .npz, see observer/io.py) "
                     "instead of the scenario's robot")
    syn.add_argument("--lipschitz-constant", type=float, default=None,
                     help="ell for --method lipschitz with --model")
    syn.add_argument("--region-rad", type=float, default=None,
                     help="region |thl| <= R of --method meanvalue (default pi/2)")

    cer = sub.add_parser("certify", help="certified decay and region of gains, as JSON")
    cer.add_argument("scenario", nargs="?", default=None)
    cer.add_argument("--gains", type=Path, default=None,
                     help="JSON from 'testbed synth' (key gains) or .npy (q, n1, p); "
                     "default: the scenario's design")
    cer.add_argument("--region-rad", type=float, default=None,
                     help="region of the best-decay search (default pi/2)")
    cer.add_argument("--beta", type=float, default=None,
                     help="decay of the largest-region search (default: the scenario's)")

    sub.add_parser("list", help="the scenarios, one line each")

    rep = sub.add_parser("report", help="write report.md with figures from run directories")
    rep.add_argument("runs", nargs="*", type=Path,
                     help="run directories (default: every directory in runs/)")
    rep.add_argument("--out", type=Path, default=None, help="report directory")
    return p


def _load(scenario_arg, method=None, beta=None, relaxation=None):
    from testbed.scenario import load_scenario

    obs = {}
    if method is not None:
        obs["method"] = method
    if beta is not None:
        obs["beta"] = beta
    if relaxation is not None:
        obs["relaxation"] = relaxation
    return load_scenario(scenario_arg, **({"observer": obs} if obs else {}))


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
    from testbed.runner import build_model, design_observer, x1_names

    if args.model is not None:
        return _synth_own_model(args)
    beta = args.beta
    if args.method == "paper" and beta is None:
        beta = 0.5  # the decay rate the paper states for its Theorem
    scenario = _load(args.scenario, args.method, beta, args.relaxation)
    _, _, model = build_model(scenario)
    if scenario.observer.method == "meanvalue":
        result = _synth_meanvalue(scenario, model, args.region_rad)
    else:
        result = design_observer(scenario, model)
    d = result.to_dict()
    d["scenario"] = scenario.name
    d["gain_rows"] = x1_names(model)
    d["gain_columns"] = list(model.output_names)
    json.dump(d, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return EXIT_OK if result.feasible else EXIT_FAIL


def _synth_meanvalue(scenario, model, region_rad):
    from observer import augmented_model, synthesize
    from testbed.robot_certificates import method_data

    aug, obs = augmented_model(model), scenario.observer
    return synthesize(aug, "meanvalue", obs.beta, margin=obs.margin,
                      relaxation=obs.relaxation, **method_data(aug, "meanvalue", region_rad))


def _read_gains(path: Path, shape: tuple[int, ...]) -> np.ndarray:
    try:
        raw = np.load(path) if path.suffix == ".npy" else json.loads(path.read_text())["gains"]
        gains = np.asarray(raw, dtype=float)
    except (KeyError, TypeError, ValueError) as exc:
        raise BadInput(f"--gains: {path}: no gains array ({exc})") from None
    if gains.shape != shape:
        raise BadInput(f"--gains: {path}: gains need shape {shape}, got {gains.shape}")
    return gains


def _cmd_certify(args) -> int:
    from observer import augmented_model
    from testbed.robot_certificates import DEFAULT_REGION_RAD, certificate_summary
    from testbed.runner import build_model, design_observer

    scenario = _load(args.scenario)
    _, _, model = build_model(scenario)
    aug = augmented_model(model)
    if args.gains is not None:
        gains, source = _read_gains(args.gains, (aug.q, aug.n1, aug.p)), str(args.gains)
    else:
        design = (_synth_meanvalue(scenario, model, args.region_rad)
                  if scenario.observer.method == "meanvalue"
                  else design_observer(scenario, model))
        if not design.feasible:
            raise RunFailed(f"certify: the scenario's design is infeasible: {design.reason}")
        gains, source = design.gains, f"design {design.method} beta={design.beta:g}"
    region = DEFAULT_REGION_RAD if args.region_rad is None else args.region_rad
    beta = scenario.observer.beta if args.beta is None else args.beta
    d = {"scenario": scenario.name, "gains": source,
         **certificate_summary(aug, gains, region_rad=region, beta=beta,
                               margin=scenario.observer.margin)}
    json.dump(d, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return EXIT_OK if d["decay_on_region"]["certified"] else EXIT_FAIL


def _fmt(x, spec=".3f"):
    return "n/a" if x is None else format(x, spec)


def _print_summary(summary: dict, out_dir: Path, stream) -> None:
    syn = summary["synthesis"]
    w = stream.write
    w(f"scenario {summary['scenario']}: {'PASS' if summary['pass'] else 'FAIL'}"
      f" (expected {summary['expect']})\n")
    w(f"  synthesis {syn['method']} beta={syn['beta']}: "
      f"{'feasible' if syn['feasible'] else 'INFEASIBLE'}, achieved decay "
      f"{_fmt(syn['achieved_decay'], '.4f')}, cond(P) {_fmt(syn['condition_number'], '.3g')}\n")
    pt = summary["paper_theorem"]
    w(f"  paper's Theorem (31) at beta=0.5: {'feasible' if pt['feasible'] else 'INFEASIBLE'}"
      " (testbed synth --method paper says why)\n")
    for f in summary["faults"]:
        mark = "ok  " if f["pass"] else "FAIL"
        w(f"  {mark} {f['name']} {f['event']:5s} at {f['onset_s']:6.2f} s: settle "
          f"{_fmt(f['settle_time_s'])} s (bound {_fmt(f['settle_bound_s'])} s)\n")
    for name, s in summary["signals"].items():
        if s["bound"] is not None or not s["pass"]:
            mark = "ok  " if s["pass"] else "FAIL"
            w(f"  {mark} {name}: max error after settling "
              f"{_fmt(s['max_abs_error_after_settling'], '.3g')} (bound {s['bound']:.3g})\n")
    if not summary["sector_ok"]:
        w(f"  FAIL the link angle left the sector |thl| <= pi "
          f"(max {summary['max_abs_link_angle']:.3f} rad)\n")
    if "failure" in summary:
        w(f"  {summary['failure']}\n")
    t = summary["timing"]
    w(f"  wall {t['wall_s']:.2f} s (synthesis {t['synthesis_s']:.2f} s, "
      f"simulation {t['simulate_s']:.2f} s) -> {out_dir}\n")


def _cmd_run(args) -> int:
    from testbed.runner import build_model, run_scenario

    scenario = _load(args.scenario, args.method, args.beta)
    out_dir = args.out if args.out is not None else Path("runs") / scenario.name
    _check_out_dir(out_dir)
    # Build everything that can fail on bad input before anything is written.
    built = build_model(scenario)
    try:
        result = run_scenario(scenario, progress=not args.quiet and sys.stderr.isatty(),
                              built=built)
    except (ValueError, ArithmeticError) as exc:  # the run itself broke: not bad input
        raise RunFailed(f"{scenario.name}: the run failed: {exc}") from None
    # Write into a temporary sibling directory, then move into place: no half-written
    # output if anything fails on the way.
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}.", dir=out_dir.parent))
    try:
        result.record.save_npz(tmp / "record.npz")
        if not args.no_rrd:
            from testbed.recording import write_recording

            rrd = tmp / f"{scenario.name}.rrd"
            write_recording(result.record, rrd, mjcf_path=scenario.mjcf_path())
            result.summary["recording"] = str(out_dir / rrd.name)
        with open(tmp / "summary.json", "w") as fh:
            json.dump(result.summary, fh, indent=2, default=_json_default)
            fh.write("\n")
        if out_dir.exists():
            shutil.rmtree(out_dir)
        os.replace(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if not args.quiet:
        _print_summary(result.summary, out_dir, sys.stdout)
    return EXIT_OK if result.summary["pass"] else EXIT_FAIL


#: What ``testbed run`` writes; an existing --out may hold only these (a previous run).
RUN_FILES = ("summary.json", "record.npz")


def _check_out_dir(out_dir: Path) -> None:
    """Refuse an --out that exists and is not a previous run directory (never delete data)."""
    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        raise BadInput(f"--out: {out_dir} exists and is not a directory")
    foreign = [p.name for p in out_dir.iterdir()
               if p.name not in RUN_FILES and p.suffix != ".rrd"]
    if foreign:
        raise BadInput(f"--out: {out_dir} exists and holds files that are not a testbed run "
                       f"({', '.join(sorted(foreign)[:3])}{', ...' if len(foreign) > 3 else ''}); "
                       "choose another directory")


def _json_default(x):
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, (np.floating, np.integer, np.bool_)):
        return x.item()
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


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
    for r in runs:
        if not r.is_dir():
            raise BadInput(f"report: {r}: no such run directory")
    for r in runs:
        for name in RUN_FILES:
            if not (r / name).is_file():
                raise BadInput(f"report: {r}: not a run directory (no {name})")
    out = args.out if args.out is not None else (Path("runs") / "report")
    out.mkdir(parents=True, exist_ok=True)
    path = write_report(runs, out)
    print(path)
    return EXIT_OK


def _one_line(exc: BaseException) -> str:
    """The message on one line (MuJoCo's XML errors span several)."""
    return " ".join(str(exc).split())


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``testbed`` console script."""
    from observer.exceptions import ModelError, SynthesisError
    from testbed.scenario import ScenarioError

    args = _parser().parse_args(argv)
    commands = {"run": _cmd_run, "synth": _cmd_synth, "certify": _cmd_certify,
                "list": _cmd_list, "report": _cmd_report}
    try:
        return commands[args.command](args)
    except RunFailed as exc:
        print(f"testbed {args.command}: {_one_line(exc)}", file=sys.stderr)
        return EXIT_FAIL
    except (BadInput, ScenarioError, ModelError, OSError,
            tomllib.TOMLDecodeError) as exc:
        print(f"testbed {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ValueError as exc:  # raised while building: e.g. an MJCF the reader refuses
        print(f"testbed {args.command}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except SynthesisError as exc:
        print(f"testbed {args.command}: solver failure: {exc}", file=sys.stderr)
        return EXIT_FAIL
    except KeyboardInterrupt:
        print(f"testbed {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
