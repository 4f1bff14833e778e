"""Why the tuned EKF keeps the faults apart and the certified per-rule Kalman gains do not
(issue 17; docs/method.md 12.4, "Why the EKF is faster").

With the tuned EKF's noise settings (``testbed/estimators/tuned/ekf.toml``) on the ZOH T-S
rules of ``SCENARIO`` this prints, as markdown:

1. per rule, the spectral radius of the Kalman predictor ``Qt_j - W_j Tt_j`` of the DARE
   with the prescribed degree of stability ``alpha`` (``observer.lmi.kalman_gains``), and
   the response of the linear error ``e+ = psi e`` (rule 2, the robot at rest) to a
   0.3 V ``fa`` step and a 0.05 rad ``fs`` step (docs/method.md 12.1): settle to 5 % and
   the other fault's peak;
2. the slow modes of the plain DARE (``alpha = 1``): modulus, how much a fault step puts
   into them (the left eigenvector), and their direction (``fa / thl`` against
   ``k / K_tau``, ``fs / thl`` against -1);
3. the EKF on ``SCENARIO``'s own samples (the run of part 4): ``P``, the predictor gain
   and the spectral radius of ``F (I - K H)`` at a few samples, against the DARE of the
   Jacobian ``F`` at the same state; the smallest and largest radius over the samples
   after 5 s;
   Two alternatives to ``alpha``: a larger link torque noise with ``alpha = 1``, and
   re-placing only the plain DARE's modes outside ``alpha`` (the DARE of their modal
   subsystem for ``Lambda_s / alpha``; every other mode and its left eigenvector kept);
4. why no ``P`` certifies them: the slow mode's frequency in each rule, and the largest
   ``rho(psi_1^a psi_2^b)^(1/(a+b))`` over ``a, b <= 150`` (a lower bound of the joint
   spectral radius of the rules' error matrices: above 1, no common ``P`` exists for any
   ``b < 1``, whatever the solver);
5. the T-S observer on the MuJoCo plant with the plain DARE gains given as a gains file
   (``observer.gains``: run, not certified), against the EKF on the same samples (the
   run's own record, in process; the gains file is written to ``--out``).

Usage (a few seconds plus one run of the scenario)::

    python docs/studies/why_ekf_faster.py [--scenario paper] [--out runs/why_ekf_faster]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
import scipy.linalg

from observer import augmented_model
from observer.lmi.kalman_gains import KalmanNoise, kalman_gains
from testbed.estimators.ekf import EKF, robot_ekf
from testbed.estimators.noise_rule import NoiseSettings, _measurement_cov, _process_cov
from testbed.robot.parameters import RobotParameters
from testbed.robot.ts_model import robot_ts_model
from testbed.run.build import model_options, sampling_setup
from testbed.run.pipeline import run_scenario
from testbed.scenario import load_scenario, read_scenario_data, scenario_from_data

ALPHAS = (1.0, 0.999, 0.99, 0.97, 0.95, 0.927)
STEPS = {"fa": 0.3, "fs": 0.05}       # the paper scenario's steps (V, rad)
TIMES_S = (5.0, 19.9, 44.9, 79.0)     # the samples at which the EKF is compared


def design_inputs(name: str):
    """Scenario, parameters, ZOH augmented model, the filters' setup and the tuned EKF's
    noise settings, ``Q`` and ``R`` (``testbed.estimators.noise_rule``)."""
    scenario = load_scenario(name)
    params = RobotParameters.from_mjcf(scenario.model_mjcf_path())
    opts = {**model_options(scenario), "discretisation": "zoh"}
    aug = augmented_model(robot_ts_model(params, **opts))
    setup = sampling_setup(scenario)
    settings, _ = EKF.default_settings()
    noise = NoiseSettings(**{**settings, "initial_std": tuple(settings["initial_std"])})
    return (scenario, params, aug, setup, noise, _process_cov(params, setup, noise),
            _measurement_cov(setup, noise))


def step_response(psi: np.ndarray, fault: int, size: float, n: int = 2000) -> np.ndarray:
    """``e_k`` (n + 1, n1) after a step of fault ``fault``: ``e_0 = -size e_fault`` (the
    predictor has not seen it, docs/method.md 12.1), ``e+ = psi e``."""
    e = np.zeros(psi.shape[0])
    e[psi.shape[0] - len(STEPS) + fault] = -size
    out = [e]
    for _ in range(n):
        e = psi @ e
        out.append(e)
    return np.array(out)


def settle_s(err: np.ndarray, size: float, T: float) -> float:
    """Time after which ``|err| <= 5 %`` of the step for good (s)."""
    bad = np.nonzero(np.abs(err) > 0.05 * size)[0]
    return 0.0 if len(bad) == 0 else float(bad[-1] + 1) * T


def linear_table(aug, Q, R, T: float) -> list[str]:
    """Part 1: per-rule radii and the rule-2 linear fault-step responses against alpha."""
    rows = ["| alpha | radius rule 1 | radius rule 2 | settle fa (s) | settle fs (s) | "
            "fa peak after fs (V) | fs peak after fa (rad) |", "|---|---|---|---|---|---|---|"]
    n1 = aug.n1
    for alpha in ALPHAS:
        W = kalman_gains(aug, KalmanNoise(Q, R, alpha))
        psi = [aug.Qt[j] - W[j] @ aug.Tt[j] for j in range(aug.q)]
        rad = [np.abs(np.linalg.eigvals(p)).max() for p in psi]
        ea = step_response(psi[1], 0, STEPS["fa"])
        es = step_response(psi[1], 1, STEPS["fs"])
        rows.append(f"| {alpha:g} | {rad[0]:.5f} | {rad[1]:.5f} | "
                    f"{settle_s(ea[:, n1 - 2], STEPS['fa'], T):.3f} | "
                    f"{settle_s(es[:, n1 - 1], STEPS['fs'], T):.3f} | "
                    f"{np.abs(es[:, n1 - 2]).max():.3g} | {np.abs(ea[:, n1 - 1]).max():.3g} |")
    return rows


def modal_gain(A: np.ndarray, C: np.ndarray, Q, R, alpha: float) -> np.ndarray:
    """The plain DARE gain plus ``V_s G``: ``V_s`` spans the invariant subspace of the
    predictor's modes outside ``alpha`` (ordered real Schur form), ``G`` the predictor gain
    of the DARE of their modal subsystem ``(Lambda_s / alpha, C V_s)`` with ``L_s' Q L_s``;
    the other modes' eigenvalues and left eigenvectors are unchanged."""
    W0 = kalman_gains_one(A, C, Q, R)
    psi0 = A - W0 @ C
    _, Zs, m = scipy.linalg.schur(psi0, output="real", sort=lambda x, y: np.hypot(x, y) > alpha)
    _, Zf, _ = scipy.linalg.schur(psi0, output="real", sort=lambda x, y: np.hypot(x, y) <= alpha)
    Vs = Zs[:, :m]
    Ls = np.linalg.inv(np.hstack([Vs, Zf[:, :A.shape[0] - m]]))[:m]
    lam, Cs = Ls @ psi0 @ Vs, C @ Vs
    S = scipy.linalg.solve_discrete_are((lam / alpha).T, Cs.T, Ls @ Q @ Ls.T, R)
    return W0 + Vs @ (lam @ S @ Cs.T @ np.linalg.inv(Cs @ S @ Cs.T + R))


def kalman_gains_one(A: np.ndarray, C: np.ndarray, Q, R) -> np.ndarray:
    """The plain DARE's predictor gain ``A S C' (C S C' + R)^-1`` of one model."""
    S = scipy.linalg.solve_discrete_are(A.T, C.T, Q, R)
    return A @ S @ C.T @ np.linalg.inv(C @ S @ C.T + R)


def alternatives(aug, params, setup, noise, R, T: float) -> list[str]:
    """Part 2b: rule 2's linear fault-step figures and the switching bound of both rules
    for the two alternatives to ``alpha``."""
    n1, out = aug.n1, []
    cases = [(f"link torque {lt:g} N m, alpha 1", lt, None)
             for lt in (1e-5, 2e-5, 1e-4, 1e-3)]
    cases += [(f"modal shift, alpha {a:g}", noise.link_torque_std, a) for a in (0.97, 0.95)]
    for name, link, alpha in cases:
        Q = _process_cov(params, setup, dataclasses.replace(noise, link_torque_std=link))
        psi = []
        for A, C in zip(aug.Qt, aug.Tt, strict=True):
            W = kalman_gains_one(A, C, Q, R) if alpha is None else modal_gain(A, C, Q, R,
                                                                              alpha)
            psi.append(A - W @ C)
        ea, es = step_response(psi[1], 0, STEPS["fa"]), step_response(psi[1], 1, STEPS["fs"])
        out.append(f"{name}: radius {np.abs(np.linalg.eigvals(psi[1])).max():.5f}, "
                   f"switching bound {switch_bound(psi)[0]:.5f}; settle fa "
                   f"{settle_s(ea[:, n1 - 2], STEPS['fa'], T):.3f} s, fs "
                   f"{settle_s(es[:, n1 - 1], STEPS['fs'], T):.3f} s, fa after fs "
                   f"{np.abs(es[:, n1 - 2]).max():.3g} V, fs after fa "
                   f"{np.abs(ea[:, n1 - 1]).max():.3g} rad")
    return out


def slow_modes(aug, Q, R, params) -> list[str]:
    """Part 2: the plain DARE's slowest modes, their excitation by a fault step and their
    direction in ``[thl, wl, fa, fs]``."""
    W = kalman_gains(aug, KalmanNoise(Q, R, 1.0))
    psi = aug.Qt[1] - W[1] @ aug.Tt[1]
    w, V = np.linalg.eig(psi)
    left = np.linalg.inv(V)               # rows: left eigenvectors, left[k] @ V[:, k] = 1
    n1 = aug.n1
    out = [f"k / K_tau = {params.stiffness / params.gear:.4f} V/rad"]
    for k in np.argsort(-np.abs(w))[:3]:
        v = V[:, k] / V[1, k]              # scaled so that the thl entry is 1
        out.append(f"|lambda| {abs(w[k]):.5f}: per fa step {abs(left[k, n1 - 2]) * 0.3:.2e},"
                   f" per fs step {abs(left[k, n1 - 1]) * 0.05:.2e} (|V[:, k]| = 1); "
                   f"direction thl 1, wl {v[3]:.3g}, fa {v[n1 - 2]:.4g}, fs {v[n1 - 1]:.4g}")
    return out


def switch_bound(psi: list[np.ndarray], n: int = 150) -> tuple[float, int, int]:
    """The largest ``rho(psi_1^a psi_2^b)^(1/(a+b))`` over ``1 <= a, b <= n``, and its
    ``a, b``: a lower bound of the joint spectral radius of the two error matrices."""
    powers = [[np.eye(psi[0].shape[0])] for _ in psi]
    for _ in range(n):
        for j, p in enumerate(psi):
            powers[j].append(p @ powers[j][-1])
    return max((np.abs(np.linalg.eigvals(powers[0][a] @ powers[1][b])).max()
                ** (1.0 / (a + b)), a, b)
               for a in range(1, n + 1) for b in range(1, n + 1))


def switching(aug, Q, R, T: float) -> list[str]:
    """Part 4: per alpha, the slow mode's frequency in each rule and :func:`switch_bound`."""
    out = []
    for alpha in ALPHAS:
        W = kalman_gains(aug, KalmanNoise(Q, R, alpha))
        psi = [aug.Qt[j] - W[j] @ aug.Tt[j] for j in range(aug.q)]
        freq = []
        for p in psi:
            w = np.linalg.eigvals(p)
            freq.append(abs(np.angle(w[np.argmax(np.abs(w))])) / T)
        best = switch_bound(psi)
        out.append(f"alpha {alpha:g}: slowest mode at {freq[0]:.2f} rad/s (rule 1), "
                   f"{freq[1]:.2f} rad/s (rule 2); max rho(psi_1^a psi_2^b)^(1/(a+b)) = "
                   f"{best[0]:.5f} at a = {best[1]}, b = {best[2]}")
    return out


def ekf_along(u: np.ndarray, y: np.ndarray, aug, Q, R, params, setup, noise, T: float
              ) -> list[str]:
    """Part 3: the EKF's covariance, gain and closed loop along a run's samples."""
    ekf = robot_ekf(params, setup, noise)
    H = ekf._fused.H
    x, P = np.zeros(aug.n1), np.diag(np.asarray(noise.initial_std[:aug.n1]) ** 2)
    marks = {int(round(t / T)) for t in TIMES_S}
    radii, out = [], []
    for k in range(len(u)):
        K = np.linalg.solve(H @ P @ H.T + R, H @ P).T
        _, F = ekf.transition(x + K @ (y[k] - H @ x), u[k])
        radii.append(np.abs(np.linalg.eigvals(F - F @ K @ H)).max())
        if k in marks:
            S = scipy.linalg.solve_discrete_are(F.T, H.T, Q, R)
            Wd = F @ S @ H.T @ np.linalg.inv(H @ S @ H.T + R)
            out.append(f"t = {k * T:.1f} s: radius EKF {radii[-1]:.5f}, DARE of F "
                       f"{np.abs(np.linalg.eigvals(F - Wd @ H)).max():.5f}; P[thl], P[wl] "
                       f"{P[1, 1]:.3g}, {P[3, 3]:.3g} (DARE {S[1, 1]:.3g}, {S[3, 3]:.3g}); "
                       f"gain fs<-y2 {(F @ K)[-1, 1]:.4f} (DARE {Wd[-1, 1]:.4f}), fa<-y3 "
                       f"{(F @ K)[-2, 2]:.4f} (DARE {Wd[-2, 2]:.4f}), wl<-y2 "
                       f"{(F @ K)[3, 1]:.4f} (DARE {Wd[3, 1]:.4f}); max |F - Qt_2| "
                       f"{np.abs(F - aug.Qt[1]).max():.2g}")
        x, P = ekf.step(x, P, u[k], y[k])
    late = np.array(radii[int(round(5.0 / T)):])
    out.append(f"radius of F (I - K H) over the samples after 5 s: {late.min():.5f} .. "
               f"{late.max():.5f}")
    return out


def fault_rows(summary: dict, name: str) -> str:
    """Slowest settle per fault, the cross peaks and the steady errors of one estimator."""
    est = summary["estimators"][name]
    settle = {f: max(e["settle_time_s"] for e in est["events"] if e["name"] == f)
              for f in STEPS}
    cross = {f: max(e["peak_error"][f] for e in est["events"] if e["name"] != f)
             for f in STEPS}
    steady = {f: est["signals"][f]["max_abs_error_after_settling"] for f in STEPS}
    return (f"| {name} | {settle['fa']:.3f} | {settle['fs']:.3f} | {cross['fa']:.3g} | "
            f"{cross['fs']:.3g} | {steady['fa']:.3g} | {steady['fs']:.3g} |")


def plain_gains_run(scenario, aug, Q, R, out: Path):
    """Part 5: the scenario with the plain DARE gains as ``observer.gains`` (ZOH rules), run
    in process; its summary (a dict) and record."""
    W = kalman_gains(aug, KalmanNoise(Q, R, 1.0))
    out.mkdir(parents=True, exist_ok=True)
    np.savez(out / "plain_dare_gains.npz", gains=W)
    data = read_scenario_data(scenario.path)
    obs = {k: v for k, v in data.get("observer", {}).items()
           if k not in ("method", "kalman_gains", "separation")}
    data["observer"] = {**obs, "discretisation": "zoh", "gains": "plain_dare_gains.npz"}
    data.update(name=f"{data['name']}_plain_dare", expect="pass")
    data.pop("expect_reason", None)
    result = run_scenario(scenario_from_data(data, out / "plain_dare.toml"))
    return json.loads(result.summary.to_json()), result.record


def main(argv: list[str] | None = None) -> None:
    """Print the five parts as markdown."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper")
    ap.add_argument("--out", type=Path, default=Path("runs/why_ekf_faster"))
    args = ap.parse_args(argv)
    scenario, params, aug, setup, noise, Q, R = design_inputs(args.scenario)
    T = scenario.sampling.sample_time_s
    print(f"## {args.scenario}: per-rule DARE gains of the tuned EKF's noise model (ZOH)\n")
    print("\n".join(linear_table(aug, Q, R, T)))
    print("\n## Alternatives to alpha (rule 2, linear error)\n")
    print("\n".join(f"* {line}" for line in alternatives(aug, params, setup, noise, R, T)))
    print("\n## The plain DARE's slowest modes (rule 2)\n")
    print("\n".join(f"* {line}" for line in slow_modes(aug, Q, R, params)))
    print("\n## Switching between the rules (why no P certifies the plain gains)\n")
    print("\n".join(f"* {line}" for line in switching(aug, Q, R, T)))
    plain, record = plain_gains_run(scenario, aug, Q, R, args.out)
    print(f"\n## The EKF along {args.scenario}'s samples\n")
    lines = ekf_along(record.u, record.y, aug, Q, R, params, setup, noise, T)
    thl = np.abs(record.z_true[:, 1]).max()
    lines.append(f"max |thl| {thl:.3f} rad: cos thl >= {np.cos(thl):.4f}, sin thl / thl >= "
                 f"{np.sin(thl) / thl:.4f}, mu_1 <= {1 - np.sin(thl) / thl:.4f}")
    print("\n".join(f"* {line}" for line in lines))
    print("\n## On the MuJoCo plant: T-S with the plain DARE gains (not certified)\n")
    print("| estimator | settle fa (s) | settle fs (s) | fa peak after fs (V) | "
          "fs peak after fa (rad) | steady fa (V) | steady fs (rad) |")
    print("|---|---|---|---|---|---|---|")
    print(fault_rows(plain, "ts"))
    print(fault_rows(plain, "ekf"))
    print(f"\nplain DARE gains: largest radius of Qt_j - W_j Tt_h "
          f"{plain['synthesis']['achieved_decay']:.5f}")


if __name__ == "__main__":
    main()
