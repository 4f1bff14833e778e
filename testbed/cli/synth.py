"""``testbed synth``: the LMI synthesis of a scenario's robot or of your own model, as JSON.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from observer.vocabulary import METHODS, RELAXATIONS  # no cvxpy: --help stays fast
from testbed.cli.common import add_no_cache, load_scenario_arg
from testbed.errors import EXIT_FAIL, EXIT_OK
from testbed.errors import BadInputError as BadInput

__all__ = [
    "add_parser",
    "command",
]


def add_parser(sub) -> None:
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
    add_no_cache(syn)


def _synth_own_model(args) -> int:
    from observer import augmented_model, check_assumptions
    from observer.cache import cached_synthesize
    from observer.exceptions import ObserverError
    from observer.io import load_model_and_vertices
    from testbed.run.pipeline import x1_names

    if args.scenario is not None:
        raise BadInput("synth: give either a SCENARIO or --model, not both")
    model, stated_vertices = load_model_and_vertices(args.model)
    beta = args.beta if args.beta is not None else (0.5 if args.method == "paper" else 0.9)
    try:
        aug = augmented_model(model)
    except ObserverError as exc:  # e.g. entries so large that eliminating Z2 overflows
        raise BadInput(f"{args.model}: {str(exc).removeprefix('model: ')}") from None
    vertices = None
    if args.method == "meanvalue":
        vertices = stated_vertices
        if vertices is None:
            raise BadInput(f"{args.model}: method 'meanvalue' needs the key "
                           "mean_value_vertices (see observer/io.py)")
    result = cached_synthesize(aug, method=args.method or "decay", beta=beta,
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


def command(args) -> int:
    from testbed.run.build import build, design_observer
    from testbed.run.pipeline import x1_names

    if args.model is not None:
        return _synth_own_model(args)
    beta = args.beta
    if args.method == "paper" and beta is None:
        beta = 0.5  # the decay rate the paper states for its Theorem
    scenario = load_scenario_arg(args.scenario, args.method, beta, args.relaxation, args.region_rad)
    model = build(scenario).model
    result = design_observer(scenario, model)
    d = result.to_dict()
    d["scenario"] = scenario.name
    d["gain_rows"] = x1_names(model)
    d["gain_columns"] = list(model.output_names)
    json.dump(d, sys.stdout, indent=2)
    sys.stdout.write("\n")
    return EXIT_OK if result.feasible else EXIT_FAIL
