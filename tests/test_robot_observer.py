"""The observer on the paper's robot (section 4; docs/method.md section 8).

1. The augmented matrices (15)-(16) of the robot, against values worked out by hand from
   the physical parameters of docs/method.md section 8 and the entries the seed prints.
2. The decay observer (beta = 0.9) on the robot's own Euler T-S model, with the
   premise computed from the estimate: every fault step is estimated to within 5 % in
   at most 0.3 s (the paper's "about 0.3 s").
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest_helpers import REFERENCE

from observer import FuzzyObserver, check_assumptions, decompose, synthesize
from testbed.robot.premise import premise_from_estimate, sector_ok, sector_weights

# docs/method.md section 8.
T = 0.012
J_M, J_L, K, B_V, K_TAU = (REFERENCE[k] for k in (
    "motor_inertia", "link_inertia", "stiffness", "damping", "gear"))
MGH = REFERENCE["mass"] * REFERENCE["gravity"] * REFERENCE["com_distance"]

# Entries as the seed prints them (4 decimals): compared to half a unit of the last digit.
PRINTED_ATOL = 5e-5
# The same entries recomputed from the parameters: the MJCF reproduces the parameters to
# rounding (~1e-16 relative), the matrices are a few products of them.
EXACT_RTOL = 1e-9


@pytest.fixture(scope="module")
def model(robot_model):
    return robot_model


@pytest.fixture(scope="module")
def aug(robot_aug):
    return robot_aug[1]


def hand_matrices(rho):
    """Qt, Rt, Mt, N, Tt, U of rule rho (0 or 1), derived by hand from (8)-(16).

    Euler rows with A22 = -T I: M = A21 / T (the accelerations), Q = A11 + A12 M puts T M
    in the velocity rows; C selects thm, thl, wm (C2 = 0, so T = C1); Fs on thl.
    """
    a, bv, c = T * K / J_M, T * B_V / J_M, T * K / J_L
    d = T * (K + rho * MGH) / J_L
    g = T * K_TAU / J_M
    Qt = np.array([
        [1, 0, T, 0, 0, 0],
        [0, 1, 0, T, 0, 0],
        [-a, a, 1 - bv, 0, g, 0],
        [c, -d, 0, 1, 0, 0],
        [0, 0, 0, 0, 1, 0],
        [0, 0, 0, 0, 0, 1],
    ])
    Rt = np.array([[0], [0], [g], [0], [0], [0]])
    Mt = np.array([
        [-K / J_M, K / J_M, -B_V / J_M, 0, K_TAU / J_M, 0],
        [K / J_L, -(K + rho * MGH) / J_L, 0, 0, 0, 0],
    ])
    N = np.array([[K_TAU / J_M], [0]])
    Tt = np.array([
        [1, 0, 0, 0, 0, 0],
        [0, 1, 0, 0, 0, 1],
        [0, 0, 1, 0, 0, 0],
    ], dtype=float)
    return {"Qt": Qt, "Rt": Rt, "Mt": Mt, "N": N, "Tt": Tt, "U": np.zeros((3, 1))}


def test_descriptor_rows_as_printed_in_the_seed(model):
    np.testing.assert_allclose(model.A[1, 5], [0.2323, -0.6443, 0, 0, 0, -0.012],
                               atol=PRINTED_ATOL)
    np.testing.assert_allclose(model.A[0, 5], [0.2323, -0.2323, 0, 0, 0, -0.012],
                               atol=PRINTED_ATOL)
    np.testing.assert_allclose(model.A[:, 4], [[-0.5838, 0.5838, -0.1492, 0, -0.012, 0]] * 2,
                               atol=PRINTED_ATOL)
    np.testing.assert_allclose(model.B[:, :, 0], [[0, 0, 0, 0, 0.2595, 0]] * 2,
                               atol=PRINTED_ATOL)
    np.testing.assert_array_equal(model.Fa, model.B)


def test_augmented_entries_as_printed(aug):
    r = aug.r
    np.testing.assert_allclose(aug.Qt[1, 2, :r], [-0.5838, 0.5838, 0.8508, 0], atol=PRINTED_ATOL)
    np.testing.assert_allclose(aug.Qt[1, 3, :r], [0.2323, -0.6443, 0, 1], atol=PRINTED_ATOL)
    np.testing.assert_allclose(aug.Qt[0, 3, :r], [0.2323, -0.2323, 0, 1], atol=PRINTED_ATOL)
    # S = [Sa 0]: the actuator fault enters the motor-velocity row only (0.2595).
    S = aug.Qt[:, :r, r:]
    np.testing.assert_allclose(S[:, 2, 0], 0.2595, atol=PRINTED_ATOL)
    np.testing.assert_array_equal(np.delete(S[:, :, 0], 2, axis=1), 0.0)
    np.testing.assert_array_equal(S[:, :, 1], 0.0)  # the sensor fault is not in the dynamics


@pytest.mark.parametrize("rule", [0, 1])
def test_augmented_matrices_against_hand_derivation(aug, rule):
    for name, want in hand_matrices(float(rule)).items():
        got = getattr(aug, name)[rule]
        np.testing.assert_allclose(got, want, rtol=EXACT_RTOL, atol=1e-12, err_msg=name)


def test_robot_assumptions_hold(model):
    report = check_assumptions(model)
    assert report.ok, [str(c) for c in report.failures]


def test_reduced_model_is_exact_for_the_robot_at_any_weights(model):
    """A12, A22 and C2 are shared by the two rules, so blending the per-rule reduced models
    (13) equals solving the blended descriptor equations (1) (see test_decomposition)."""
    r = model.r
    for i in range(1, model.q):
        np.testing.assert_array_equal(model.A[i, :r, r:], model.A[0, :r, r:])
        np.testing.assert_array_equal(model.A[i, r:, r:], model.A[0, r:, r:])
        np.testing.assert_array_equal(model.C[i, :, r:], model.C[0, :, r:])
    red = decompose(model)
    rng = np.random.default_rng(0)
    z = np.concatenate([rng.normal(size=r) * 0.3, np.zeros(2)])
    for _ in range(20):
        mu = sector_weights(z[1])
        u, fa, fs = rng.normal(size=1), rng.normal(size=1), rng.normal(size=1)
        f = np.concatenate([fa, fs])
        zc, z1_next = model.step(mu, z, u, fa, fs)

        def blend(K, mu=mu):
            return np.einsum("i,ijk->jk", mu, K)

        # Entries up to ~50 (k/J_m); rounding of a few products.
        np.testing.assert_allclose(
            z1_next, blend(red.Q) @ z[:r] + blend(red.R) @ u + blend(red.S) @ f, atol=1e-12)
        np.testing.assert_allclose(
            zc[r:], blend(red.M) @ z[:r] + blend(red.N) @ u + blend(red.P) @ f, atol=1e-11)
        z = np.concatenate([z1_next, np.zeros(2)])


# ------------------------------------------------------------------- fault estimation
HORIZON_S = 40.0
FAULTS = {  # name -> (column of f, magnitude, windows [start, end) in s)
    "fa": (0, 0.3, [(10.0, 20.0)]),
    "fs": (1, 0.05, [(15.0, 25.0)]),
}
BAND = 0.05  # 5 % of the step
SETTLE_BOUND_S = 0.3


def fault_signals(t):
    F = np.zeros((t.size, 2))
    for col, mag, windows in FAULTS.values():
        for start, end in windows:
            F[(t >= start) & (t < end), col] = mag
    return F


def simulate_truth(model, t, u, F):
    """The robot's own Euler T-S model, weights from the TRUE link angle, no noise."""
    N = t.size
    z = np.zeros(model.n)
    Y = np.empty((N, model.p))
    Z = np.empty((N, model.n))
    for k in range(N):
        mu = sector_weights(z[1])
        zc, z1_next = model.step(mu, z, u[k], F[k, :1], F[k, 1:])
        Y[k] = model.output(mu, zc, u[k], F[k, :1], F[k, 1:])
        Z[k] = zc
        z = np.concatenate([z1_next, np.zeros(model.n - model.r)])
    return Z, Y


def settle_times(t, F, F_hat):
    """Per fault edge: first time after the edge from which the estimate stays within
    BAND * |step| of the true fault until the next change of ANY injected fault."""
    edges = sorted({int(k) for col in range(F.shape[1])
                    for k in np.flatnonzero(np.diff(F[:, col])) + 1})
    out = []
    for col in range(F.shape[1]):
        for k0 in np.flatnonzero(np.diff(F[:, col])) + 1:
            step = F[k0, col] - F[k0 - 1, col]
            k_end = next((e for e in edges if e > k0), t.size)
            outside = np.abs(F_hat[k0:k_end, col] - F[k0:k_end, col]) > BAND * abs(step)
            bad = np.flatnonzero(outside)
            k_settle = k0 if bad.size == 0 else k0 + bad[-1] + 1
            settled = k_settle < k_end
            out.append((col, t[k0], step, t[k_settle] - t[k0] if settled else np.inf))
    return out


@pytest.fixture(scope="module")
def run(model, aug):
    res = synthesize(aug, "decay", 0.9)
    assert res.feasible, res.reason
    T_s = model.sample_time
    t = np.arange(int(round(HORIZON_S / T_s))) * T_s
    u = (0.5 * np.sin(0.5 * t) + 0.2 * np.sin(1.3 * t))[:, None]
    F = fault_signals(t)
    Z, Y = simulate_truth(model, t, u, F)
    traj = FuzzyObserver(aug, res.gains, premise_from_estimate).run(u, Y)
    return t, F, Z, traj


def test_truth_stays_in_the_sector(run):
    _, _, Z, traj = run
    assert sector_ok(Z[:, 1]) and sector_ok(traj.x1[:, 1])


def test_fault_estimates_settle_within_0_3_s_of_every_step(run):
    t, F, _, traj = run
    r = 4
    results = settle_times(t, F, traj.x1[:, r:])
    assert len(results) == 4  # fa on, fa off, fs on, fs off
    onsets = [res for res in results if res[2] > 0]
    assert len(onsets) == 2
    for col, t0, step, settle in results:
        assert settle <= SETTLE_BOUND_S, (
            f"fault {col} step {step:+g} at {t0:.3f} s settles in {settle:.3f} s"
        )


def test_no_false_alarm_and_exact_convergence_on_the_own_model(run):
    t, F, Z, traj = run
    r = 4
    before = t < 10.0
    # Zero initial error and no fault: the estimate is the truth (rounding only).
    assert np.abs(traj.x1[before, r:]).max() < 1e-9
    # After the last fault edge (25 s) and 5 s of settling, the own-model error vanishes.
    late = t > 30.0
    assert np.abs(traj.x1[late, :r] - Z[late, :r]).max() < 1e-8
    assert np.abs(traj.x1[late, r:] - F[late]).max() < 1e-8
    assert np.abs(traj.x2[late] - Z[late, r:]).max() < 1e-6  # accelerations: ~50x larger
