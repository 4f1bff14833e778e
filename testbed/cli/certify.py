"""``testbed certify``: the certified decay and region of gains, as JSON.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from testbed.cli.common import add_no_cache, load_scenario_arg
from testbed.errors import EXIT_FAIL, EXIT_OK
from testbed.errors import BadInputError as BadInput
from testbed.errors import RunFailedError as RunFailed

if TYPE_CHECKING:
    import numpy as np

__all__ = [
    "add_parser",
    "command",
]


def add_parser(sub) -> None:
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
    add_no_cache(cer)


def _read_gains(path: Path, shape: tuple[int, ...]) -> np.ndarray:
    import numpy as np  # here: `testbed --help` does not import numpy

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


def command(args) -> int:
    from observer import augmented_model
    from testbed.robot.certificates import certificate_summary
    from testbed.run.build import build, design_observer

    scenario = load_scenario_arg(args.scenario, region_rad=args.region_rad)
    if scenario.model.sector_rad != math.pi:  # the vertices are those of rho = 0, 1
        raise BadInput(f"{scenario.path}: model.sector_rad = {scenario.model.sector_rad:g}: "
                       "the mean-value certificate is derived for the rules rho = 0, 1 of "
                       "|thl| <= pi only; leave sector_rad out")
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
