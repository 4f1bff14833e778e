"""Predicted steady fault-estimate bias for a stated parameter mismatch, against the sweep.

For each parameter of the plant off by +-5 % (the observer on the nominal model, decay
gains at beta 0.9 as in the paper scenario), the exact equilibrium of plant and observer
(:func:`observer.steady_state_bias` through :func:`testbed.robot.certificates.worst_steady_bias`)
at the paper scenario's largest input (the sum of its sine amplitudes, 0.7 V), with both
faults on at the scenario's magnitudes (0.3 V, 0.05 rad),
next to the largest error after settling the sweep measured
(``runs/sweeps/mismatch_parameters/table.csv``, from
``testbed sweep scenarios/sweeps/mismatch_parameters.toml``). Prints a markdown table::

    python docs/studies/predicted_bias.py [runs/sweeps]
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np

from observer import augmented_model
from testbed.robot.certificates import parameter_box_plant, worst_steady_bias
from testbed.robot.parameters import SCALED_FIELD
from testbed.run.build import build, design_observer, model_options
from testbed.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
def measured(sweeps: Path) -> dict[tuple[str, float], dict[str, float]]:
    """``(parameter, factor) -> {fault: max |error| after settling}`` from the sweep table."""
    out = {}
    with open(sweeps / "mismatch_parameters" / "table.csv", newline="") as fh:
        for row in csv.DictReader(fh):
            for name, factor in json.loads(row["plant.perturb.scale"]).items():
                out[(name, float(factor))] = {
                    f: float(row[f"ts.error_after_settling.{f}"]) for f in ("fa", "fs")}
    return out


def main() -> None:
    sweeps = Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "runs" / "sweeps"
    scenario = load_scenario("paper")
    built = build(scenario)
    aug = augmented_model(built.model)
    gains = design_observer(scenario, built.model, aug=aug).gains
    kwargs = model_options(scenario)
    # The largest input of the paper scenario's sines, and both faults on at their size.
    u = np.array([scenario.input.offset + sum(abs(a) for a in scenario.input.amplitudes)])
    faults = np.array([next(f.magnitude for f in scenario.faults if f.channel == channel)
                       for channel in ("actuator", "sensor")])
    seen = measured(sweeps)
    print("| plant parameter | factor | predicted steady bias fa (V) | fs (rad) | "
          "measured max error after settling fa (V) | fs (rad) |")
    print("|---|---|---|---|---|---|")
    for name, field in SCALED_FIELD.items():
        for factor in (0.95, 1.05):
            box = parameter_box_plant(built.params, {field: (factor, factor)}, **kwargs)
            worst = worst_steady_bias(aug, gains, box, u, faults)
            fa, fs = (abs(b) for b in worst["bias"])
            got = seen.get((name, factor), {"fa": float("nan"), "fs": float("nan")})
            print(f"| {name} | {factor:g} | {fa:.3g} | {fs:.3g} | {got['fa']:.3g} | "
                  f"{got['fs']:.3g} |")


if __name__ == "__main__":
    main()
