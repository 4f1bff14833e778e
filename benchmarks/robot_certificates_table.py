"""Region against certified decay on the robot for decay, l2 and meanvalue gains (issue 9).

For each design it prints the best decay certified with the unmeasured premise (the
mean-value LMI in P only, docs/method.md section 9) on |thl|, |thl_hat| <= region, for a list
of regions, and the largest region with decay beta and with any decay < 1.  Then the
design side: for meanvalue gains designed at each region, the decay they certify, and the
largest region for which a meanvalue design at b = 1 - 1e-6 exists (bisection).
A measurement, not a test; run ``python benchmarks/robot_certificates_table.py [OUT_DIR]``.

It also writes, into ``OUT_DIR`` (default ``docs/``), ``region_decay.png`` (the best
certified decay of each design against the region, every 5 degrees) and
``region_decay.md`` (the table above, and the figures behind it).

Measured 2026-12-14 (best certified decay; "none": no b < 1 certified; contended machine,
112 s):

    gains / region (deg)   10     30     60     90     105    120    135+   b=0.9  b<1
    decay b=0.9          0.8271 0.8305 0.8461 0.9148 0.9588 0.9924 none   85.9   123.7
    l2 b=0.9             0.8715 0.8849 0.9283 0.9993 none   none   none   42.1   89.8
    meanvalue 90d b=0.9  0.7972 0.8012 0.8171 0.8953 0.9506 0.9910 none   91.3   124.3
    meanvalue 120d b=.99 0.8889 0.8916 0.9021 0.9257 0.9490 0.9899 none   56.2   124.3

Largest region with any meanvalue design at b < 1: 124.3 deg.
"""

from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from observer import augmented_model, synthesize
from observer.certify import ANY_DECAY, Certificate, certified_decay, largest_certified_region
from testbed.plant import DEFAULT_MJCF
from testbed.report.figures import region_decay_figure
from testbed.robot.certificates import mean_value_vertices, vertices_of_region
from testbed.robot.parameters import RobotParameters
from testbed.robot.ts_model import robot_ts_model

REGIONS_DEG = (10, 30, 60, 90, 105, 120, 135, 150, 180)
CURVE_DEG = tuple(range(5, 181, 5))
BETA = 0.9
assert set(REGIONS_DEG) <= set(CURVE_DEG)  # the table reads the curve's certificates


def robot_aug():
    return augmented_model(robot_ts_model(RobotParameters.from_mjcf(DEFAULT_MJCF)))


def _deg(c) -> str:
    return f"{math.degrees(c.region):.1f}" if c.certified else "none"


def certificates(aug, gains) -> dict[int, Certificate]:
    """The best certified decay of ``gains`` on each region of CURVE_DEG, computed once."""
    return {deg: certified_decay(aug, gains, mean_value_vertices(aug, math.radians(deg)))
            for deg in CURVE_DEG}


def table_for(aug, name: str, gains, certs: dict[int, Certificate]) -> str:
    """One markdown row: the best decay on each of REGIONS_DEG (from ``certs``), the two
    largest regions."""
    cells = [f"{certs[deg].decay:.4f}" if certs[deg].certified else "none"
             for deg in REGIONS_DEG]
    at = largest_certified_region(aug, gains, vertices_of_region(aug), BETA,
                                  region_max=math.pi)
    anyd = largest_certified_region(aug, gains, vertices_of_region(aug), ANY_DECAY,
                                    region_max=math.pi)
    row = f"| {name:<18} | " + " | ".join(cells) + f" | {_deg(at)} | {_deg(anyd)} |"
    print(row, flush=True)
    return row


def decay_curve(certs: dict[int, Certificate]) -> list[float | None]:
    """The best certified decay on every region of CURVE_DEG (None: not certified)."""
    return [certs[deg].decay if certs[deg].certified else None for deg in CURVE_DEG]


def largest_designable_region(aug, tol: float = 1e-3) -> float:
    lo, hi = 0.0, math.pi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        res = synthesize(aug, "meanvalue", ANY_DECAY, vertices=mean_value_vertices(aug, mid))
        lo, hi = (mid, hi) if res.feasible else (lo, mid)
    return lo


def designs_of(aug) -> list[tuple[str, object]]:
    """decay and l2 at BETA; meanvalue designed on 90 and 120 deg at the first feasible b."""
    designs = [("decay b=0.9", synthesize(aug, "decay", BETA)),
               ("l2 b=0.9", synthesize(aug, "l2", BETA))]
    for deg in (90, 120):
        r = math.radians(deg)
        for beta in (BETA, 0.99, 0.999):
            res = synthesize(aug, "meanvalue", beta, vertices=mean_value_vertices(aug, r))
            if res.feasible:
                designs.append((f"meanvalue {deg}d b={beta:g}", res))
                break
    return designs


def main(out_dir: Path) -> None:
    start = time.perf_counter()
    aug = robot_aug()
    head = (f"best certified decay on |thl|, |thl_hat| <= region (deg); last two columns: "
            f"largest region (deg) at b = {BETA:g} and at any b < 1")
    header = ("| gains              | " + " | ".join(f"{d}" for d in REGIONS_DEG)
              + f" | region b={BETA:g} | region b<1 |")
    rule = "|" + "---|" * (len(REGIONS_DEG) + 3)
    print(head, header, rule, sep="\n")
    designs = designs_of(aug)
    certs = {name: certificates(aug, res.gains) for name, res in designs}
    rows = [table_for(aug, name, res.gains, certs[name]) for name, res in designs]
    designable = math.degrees(largest_designable_region(aug))
    tail = f"largest region with a meanvalue design at any b < 1: {designable:.1f} deg"
    print(tail, flush=True)
    curves = {name: (list(CURVE_DEG), decay_curve(certs[name])) for name, _ in designs}
    out_dir.mkdir(parents=True, exist_ok=True)
    region_decay_figure(curves, out_dir / "region_decay.png", beta=BETA,
                        title="Robot: best certified decay (mean-value LMI, premise from "
                              "the estimate)")
    elapsed = time.perf_counter() - start
    (out_dir / "region_decay.md").write_text("\n".join(
        [f"Written by `python benchmarks/robot_certificates_table.py` in {elapsed:.0f} s "
         "(wall clock, a shared machine).", "", head + ":", "", header, rule, *rows, "",
         tail + ".", "", "![Best certified decay against the region](region_decay.png)",
         ""]))
    print(f"{out_dir / 'region_decay.png'}, {out_dir / 'region_decay.md'} "
          f"({elapsed:.0f} s)")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parents[1] / "docs")
