"""Per-rule Kalman gains on a narrower sector ``|thl| <= R`` (``[model] sector_rad``;
docs/method.md 12.4, "A narrower sector"): which ``R`` and ``alpha`` a common ``P``
certifies.

With the tuned EKF's noise settings (``testbed/estimators/tuned/ekf.toml``, as
docs/studies/why_ekf_faster.py) on the robot's rules ``rho = sin(R)/R`` and ``rho = 1``
this prints, as markdown, per discretisation, ``R`` and ``alpha``:

* the largest spectral radius of the rules' error matrices ``psi_j = Qt_j - W_j Tt_j``;
* a lower bound of their joint spectral radius: the largest
  ``rho(psi_1^a psi_2^b)^(1/(a+b))`` over ``a, b < 80`` (above 1: no common ``P`` for
  any ``b < 1``);
* the smallest decay ``b`` the testbed's ``kalman_gains`` certificate (a common ``P >= I``
  for the decay blocks, verified at the returned point) proves, by bisection between the
  spectral radius and 0.99999 (``none``: not even 0.99999);
* ``common P``: the smallest ``max_j ||psi_j||_P`` a second, better scaled search finds
  (the LMI solved in the coordinates of the Lyapunov matrix of the rules' mean, so that
  ``P`` near the identity is a candidate; ``cond P <= 1e3`` there): below 1 a common
  ``P`` exists (some ``b < 1`` is provable), above 1 none was found.

Usage (about a minute)::

    python docs/studies/narrow_sector.py
"""

from __future__ import annotations

import math

import cvxpy as cp
import numpy as np
import scipy.linalg

from observer import augmented_model, synthesize
from observer.lmi.kalman_gains import KalmanNoise, kalman_gains
from testbed.estimators.ekf import EKF
from testbed.estimators.noise_rule import NoiseSettings, _measurement_cov, _process_cov
from testbed.robot.parameters import RobotParameters
from testbed.robot.ts_model import robot_ts_model
from testbed.run.build import model_options, sampling_setup
from testbed.scenario import load_scenario

#: (discretisation, R, alpha) of the table.
CASES = [("euler", math.pi, 1.0), ("euler", 0.3, 1.0), ("euler", 1.0, 1.0),
         ("zoh", math.pi, 1.0), ("zoh", math.pi, 0.999), ("zoh", 0.1, 1.0),
         ("zoh", 0.2, 1.0), ("zoh", 0.22, 1.0), ("zoh", 0.24, 1.0), ("zoh", 0.26, 1.0),
         ("zoh", 0.3, 1.0), ("zoh", 0.26, 0.999), ("zoh", 0.3, 0.999), ("zoh", 0.5, 0.999),
         ("zoh", 0.3, 0.9995), ("zoh", 0.5, 0.9995)]


def noise_model(scenario):
    """The tuned EKF's ``Q`` and ``R`` for ``scenario``'s sensors, and its parameters."""
    params = RobotParameters.from_mjcf(scenario.model_mjcf_path())
    setup = sampling_setup(scenario)
    settings, _ = EKF.default_settings()
    noise = NoiseSettings(**{**settings, "initial_std": tuple(settings["initial_std"])})
    return params, _process_cov(params, setup, noise), _measurement_cov(setup, noise)


def switching_bound(psi: list[np.ndarray], n: int = 80) -> float:
    """``max rho(psi_1^a psi_2^b)^(1/(a+b))`` over ``1 <= a, b < n``."""
    p1, p2 = [np.eye(len(psi[0]))], [np.eye(len(psi[0]))]
    for _ in range(n):
        p1.append(p1[-1] @ psi[0])
        p2.append(p2[-1] @ psi[1])
    return max(np.abs(np.linalg.eigvals(p1[a] @ p2[b])).max() ** (1 / (a + b))
               for a in range(1, n) for b in range(1, n))


def smallest_certified(aug, options: dict, low: float, steps: int = 8) -> float | None:
    """The smallest ``b`` the ``kalman_gains`` certificate proves (bisection), or None."""
    high = 0.99999
    if not synthesize(aug, "kalman_gains", high, options=options).feasible:
        return None
    for _ in range(steps):
        mid = 0.5 * (low + high)
        if synthesize(aug, "kalman_gains", mid, options=options).feasible:
            high = mid
        else:
            low = mid
    return high


def common_p_contraction(psi: list[np.ndarray], bound: float = 1e3) -> float | None:
    """The smallest ``max_j ||psi_j||_P`` found with ``I <= P <= bound I`` in the
    coordinates ``S = P0^(1/2)`` (``P0``: the Lyapunov matrix of the rules' mean)."""
    n = len(psi[0])
    mean = 0.5 * (psi[0] + psi[1])
    P0 = scipy.linalg.solve_discrete_lyapunov(mean.T, np.eye(n))
    S = np.real(scipy.linalg.sqrtm(0.5 * (P0 + P0.T)))
    scaled = [S @ m @ np.linalg.inv(S) for m in psi]
    P, t = cp.Variable((n, n), symmetric=True), cp.Variable()
    cons = [P >> np.eye(n), P << bound * np.eye(n)]
    cons += [P - m.T @ P @ m >> t * np.eye(n) for m in scaled]
    try:
        cp.Problem(cp.Maximize(t), cons).solve(solver="CLARABEL")
    except cp.error.SolverError:
        return None
    if P.value is None:
        return None
    Pv = S @ (0.5 * (P.value + P.value.T)) @ S
    w, V = np.linalg.eigh(Pv)
    half = V @ np.diag(w ** -0.5) @ V.T
    return max(np.linalg.eigvalsh(half @ m.T @ Pv @ m @ half).max() for m in psi) ** 0.5


def _fmt(value: float | None) -> str:
    return "none" if value is None else f"{value:.5f}"


def row(scenario, params, Q, Rm, disc: str, R: float, alpha: float) -> str:
    """One table row."""
    opts = {**model_options(scenario), "discretisation": disc, "sector_rad": R}
    aug = augmented_model(robot_ts_model(params, **opts))
    W = kalman_gains(aug, KalmanNoise(Q, Rm, alpha))
    psi = [aug.Qt[j] - W[j] @ aug.Tt[j] for j in range(aug.q)]
    radius = max(np.abs(np.linalg.eigvals(m)).max() for m in psi)
    options = {"process": Q, "measurement": Rm, "alpha": alpha}
    best = smallest_certified(aug, options, radius)
    contraction = common_p_contraction(psi)
    r_text = "pi" if R == math.pi else f"{R:g}"
    return (f"| {disc} | {r_text} | {alpha:g} | {radius:.5f} | {switching_bound(psi):.5f} | "
            f"{_fmt(best)} | {_fmt(contraction)} |")


def main() -> None:
    """Print the table for ``paper``'s sensors."""
    scenario = load_scenario("paper")
    params, Q, Rm = noise_model(scenario)
    print("| rules | R (rad) | alpha | max rho(psi_j) | switching bound | smallest certified "
          "b | common P: max ||psi_j||_P |")
    print("|---|---|---|---|---|---|---|")
    for disc, R, alpha in CASES:
        print(row(scenario, params, Q, Rm, disc, R, alpha), flush=True)


if __name__ == "__main__":
    main()
