"""How far the EKF's float64 estimates are from the same filter in extended precision (not a test).

The EKF's one-pass sample (:mod:`observer.ekf_fused`, the scalar RK4 of
:mod:`testbed.estimators.ekf_transition`) groups the products of the separate update and
prediction differently, so its estimates differ from the separate steps' in the last
digits.  This script measures both against the filter evaluated in ``np.longdouble``
(x86: 64-bit significand, rounding ~5e-20) on a scenario's record: the separate update and
prediction of :class:`observer.filters.ExtendedKalmanFilter` (Joseph form, the RK4 chain
rule of :func:`testbed.estimators.ekf.rk4_step`), every number in long double.  It prints,
per state column, ``max |x - x_ld| / max |x_ld|`` for the separate steps (a callable
output) and the one-pass sample (the shipped filter), and the same between the two.

    python benchmarks/ekf_precision.py [scenario ...]      (default: paper large_swing)
"""

from __future__ import annotations

import sys

import numpy as np

from testbed.estimators.ekf import rk4_step, robot_ekf
from testbed.estimators.noise_rule import _N_MECH, INITIAL_STD, RobotFilterSetup
from testbed.run.build import build
from testbed.run.simulate import simulate
from testbed.scenario import load_scenario

LD = np.longdouble


def _rk4_ld(p: dict, x: np.ndarray, v, h, substeps: int) -> tuple[np.ndarray, np.ndarray]:
    """``rk4_step`` in long double: the state and ``d x_next / d [x, fa]`` (chain rule)."""
    state = np.zeros((5, 6), dtype=LD)
    state[:4, 0] = x[:4]
    state[4, 0] = x[4]
    state[:, 1:] = np.eye(5, dtype=LD)
    for _ in range(substeps):
        total = np.zeros((5, 6), dtype=LD)
        stage = state
        for c, w in ((LD(0.5), 1), (LD(0.5), 2), (LD(1), 2), (None, 1)):
            s = stage[:, 0]
            spring = p["k"] * (s[0] - s[1])
            slope = np.zeros((5, 6), dtype=LD)
            slope[:4, 0] = [s[2], s[3], (-spring - p["dm"] * s[2] + p["gear"] * v) / p["jm"],
                            (spring - p["dl"] * s[3] - p["mgh"] * np.sin(s[1])) / p["jl"]]
            jac = np.zeros((5, 5), dtype=LD)
            jac[0, 2] = jac[1, 3] = 1
            jac[2] = [-p["k"] / p["jm"], p["k"] / p["jm"], -p["dm"] / p["jm"], 0,
                      p["gear"] / p["jm"]]
            jac[3, :4] = [p["k"] / p["jl"], -(p["k"] + p["mgh"] * np.cos(s[1])) / p["jl"], 0,
                          -p["dl"] / p["jl"]]
            slope[:, 1:] = jac @ stage[:, 1:]
            total += w * slope
            if c is not None:
                stage = state + (c * h) * slope
        state = state + (h / 6) * total
    return state[:4, 0], state[:4, 1:]


def long_double_ekf(ekf, params, setup: RobotFilterSetup, u, y, x0, P0) -> np.ndarray:
    """The separate update and prediction of the EKF, every number in long double."""
    H = ekf.output(np.zeros(ekf.n), np.zeros(1))[1].astype(LD)
    Q, R = ekf.Q.astype(LD), ekf.R.astype(LD)
    p = {"k": LD(params.stiffness), "dm": LD(params.damping), "gear": LD(params.gear),
         "jm": LD(params.motor_inertia), "dl": LD(params.link_damping),
         "mgh": LD(params.mgh), "jl": LD(params.link_inertia)}
    h, n = LD(setup.sample_time) / 4, ekf.n
    x, P = x0.astype(LD), P0.astype(LD)
    X = np.empty((len(y), n), dtype=LD)
    for k in range(len(y)):
        X[k] = x
        ok = np.isfinite(y[k])
        if ok.any():
            Hs, Rs = H[ok], R[np.ix_(ok, ok)]
            S = Hs @ P @ Hs.T + Rs
            K = P @ Hs.T @ _inverse_ld(S)
            x = x + K @ (y[k, ok].astype(LD) - Hs @ x)
            IKH = np.eye(n, dtype=LD) - K @ Hs
            P = IKH @ P @ IKH.T + K @ Rs @ K.T
        mech, phi = _rk4_ld(p, x, LD(u[k, 0]) + x[_N_MECH], h, 4)
        F = np.eye(n, dtype=LD)
        F[:_N_MECH, : _N_MECH + 1] = phi
        x = np.concatenate([mech, x[_N_MECH:]])
        P = F @ P @ F.T + Q
        P = (P + P.T) / 2
    return X


def _inverse_ld(S: np.ndarray) -> np.ndarray:
    """Gauss-Jordan inverse in long double (numpy's LAPACK has no long double)."""
    n = S.shape[0]
    A = np.concatenate([S, np.eye(n, dtype=LD)], axis=1)
    for i in range(n):
        j = i + int(np.argmax(np.abs(A[i:, i])))
        A[[i, j]] = A[[j, i]]
        A[i] /= A[i, i]
        for r in range(n):
            if r != i:
                A[r] -= A[r, i] * A[i]
    return A[:, n:]


def _chain_rule_transition(params, setup: RobotFilterSetup):
    """The EKF's transition before the scalar one: :func:`rk4_step`, arrays and chain rule."""

    def transition(x, u):
        mech, phi = rk4_step(params, x[:_N_MECH], float(u[0]), x[_N_MECH], setup.sample_time)
        F = np.eye(setup.n_state)
        F[:_N_MECH, : _N_MECH + 1] = phi
        return np.concatenate([mech, x[_N_MECH:]]), F

    return transition


def _column_error(x: np.ndarray, ref: np.ndarray) -> str:
    err = np.abs(x - ref).max(axis=0) / np.abs(ref).max(axis=0)
    return " ".join(f"{float(e):8.1e}" for e in err)


def compare(name: str) -> None:
    """Print the three comparisons of the module docstring for one scenario."""
    scenario = load_scenario(name)
    built = build(scenario)
    trace = simulate(scenario, built.plant)
    setup = RobotFilterSetup(scenario.sampling.sample_time_s, tuple(scenario.sampling.outputs),
                             scenario.sampling.sensor_fault_output, trace.noise_std,
                             trace.quantisation)
    ekf = robot_ekf(built.params, setup)
    x0 = np.zeros(ekf.n)
    P0 = np.diag(np.asarray(INITIAL_STD[: ekf.n]) ** 2)
    one_pass = ekf.run(trace.u, trace.y, x0, P0).x_pred
    H = ekf.output(x0, trace.u[0])[1]
    separate = type(ekf)(_chain_rule_transition(built.params, setup),
                         lambda x, u: (H @ x, H), ekf.Q, ekf.R)
    split = separate.run(trace.u, trace.y, x0, P0).x_pred
    ref = long_double_ekf(ekf, built.params, setup, trace.u, trace.y, x0, P0)
    print(f"{name}: max |x - x_ld| / max |x_ld| per column of [thm thl wm wl fa (fs)]")
    print(f"  separate update + prediction (float64): {_column_error(split, ref)}")
    print(f"  one-pass sample, shipped     (float64): {_column_error(one_pass, ref)}")
    print(f"  one-pass against separate             : {_column_error(one_pass, split)}")


if __name__ == "__main__":
    for arg in sys.argv[1:] or ["paper", "large_swing"]:
        compare(arg)
