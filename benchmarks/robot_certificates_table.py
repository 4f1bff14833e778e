"""Region against certified decay on the robot for decay, l2 and meanvalue gains (issue 9).

For each design it prints the best decay certified with the unmeasured premise (the
mean-value LMI in P only, docs/method.md section 9) on |thl|, |thl_hat| <= region, for a list
of regions, and the largest region with decay beta and with any decay < 1.  Then the
design side: for meanvalue gains designed at each region, the decay they certify, and the
largest region for which a meanvalue design at b = 1 - 1e-6 exists (bisection).
A measurement, not a test; run ``python benchmarks/robot_certificates_table.py``.

Measured 2026-12-14 (best certified decay; "none": no b < 1 certified):

    gains / region (deg)   10     30     60     90     105    120    135+   b=0.9  b<1
    decay b=0.9          0.8657 0.8668 0.8792 0.9182 0.9606 0.9932 none   82.7   123.9
    l2 b=0.9             0.8715 0.8849 0.9283 0.9993 none   none   none   42.1   89.8
    meanvalue 90d b=0.9  0.7972 0.8012 0.8171 0.8953 0.9506 0.9910 none   91.3   124.3
    meanvalue 120d b=.99 0.8889 0.8916 0.9021 0.9257 0.9490 0.9899 none   56.2   124.3

Largest region with any meanvalue design at b < 1: 124.3 deg.
"""

from __future__ import annotations

import math

import mujoco

from observer import augmented_model, synthesize
from observer.certify import ANY_DECAY, certified_decay, largest_certified_region
from testbed.plant import DEFAULT_MJCF
from testbed.robot_certificates import mean_value_vertices, vertices_of_region
from testbed.robot_model import RobotParameters, robot_ts_model

REGIONS_DEG = (10, 30, 60, 90, 105, 120, 135, 150, 180)
BETA = 0.9


def robot_aug():
    params = RobotParameters.from_mujoco(mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF)))
    return augmented_model(robot_ts_model(params))


def table_for(aug, name: str, gains) -> None:
    cells = []
    for deg in REGIONS_DEG:
        c = certified_decay(aug, gains, mean_value_vertices(aug, math.radians(deg)))
        cells.append(f"{c.decay:.4f}" if c.certified else "none")
    at = largest_certified_region(aug, gains, vertices_of_region(aug), BETA,
                                  region_max=math.pi)
    anyd = largest_certified_region(aug, gains, vertices_of_region(aug), ANY_DECAY,
                                    region_max=math.pi)

    def deg(c):
        return f"{math.degrees(c.region):.1f}" if c.certified else "none"

    print(f"| {name:<18} | " + " | ".join(cells) + f" | {deg(at)} | {deg(anyd)} |", flush=True)


def largest_designable_region(aug, tol: float = 1e-3) -> float:
    lo, hi = 0.0, math.pi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        res = synthesize(aug, "meanvalue", ANY_DECAY, vertices=mean_value_vertices(aug, mid))
        lo, hi = (mid, hi) if res.feasible else (lo, mid)
    return lo


def main() -> None:
    aug = robot_aug()
    print(f"best certified decay on |thl|, |thl_hat| <= region (deg); last two columns: "
          f"largest region (deg) at b = {BETA:g} and at any b < 1")
    print("| gains              | " + " | ".join(f"{d}" for d in REGIONS_DEG)
          + f" | region b={BETA:g} | region b<1 |")
    designs = [("decay b=0.9", synthesize(aug, "decay", BETA)),
               ("l2 b=0.9", synthesize(aug, "l2", BETA))]
    for deg in (90, 120):
        r = math.radians(deg)
        for beta in (BETA, 0.99, 0.999):
            res = synthesize(aug, "meanvalue", beta, vertices=mean_value_vertices(aug, r))
            if res.feasible:
                designs.append((f"meanvalue {deg}d b={beta:g}", res))
                break
    for name, res in designs:
        table_for(aug, name, res.gains)
    print(f"largest region with a meanvalue design at any b < 1: "
          f"{math.degrees(largest_designable_region(aug)):.1f} deg")


if __name__ == "__main__":
    main()
