"""The mean-value (DMVT) certificate (issue 9): its blocks against the error dynamics of
observer (17) simulated on the exact T-S robot model with the estimate's premise, the decay
its gains achieve along a simulation, and certify() on gains with a known answer."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from model_factory import random_model

from observer import (
    FuzzyObserver,
    augmented_model,
    certified_decay,
    largest_certified_region,
    lmi_blocks,
    synthesize,
)
from observer.lmi.decay import contraction
from testbed.errors import BadInputError
from testbed.plant import DEFAULT_MJCF
from testbed.robot.certificates import (
    check_mean_value_structure,
    mean_value_vertices,
    vertices_of_region,
)
from testbed.robot.parameters import RobotParameters
from testbed.robot.premise import premise_from_estimate, sector_weights
from testbed.robot.ts_model import robot_ts_model

REGION = math.pi / 2
LINK = 1  # X1 = [thm, thl, wm, wl, fa, fs]


@pytest.fixture(scope="module")
def robot(robot_aug):
    return robot_aug


@pytest.fixture(scope="module")
def meanvalue(robot):
    _, aug = robot
    res = synthesize(aug, "meanvalue", 0.9, vertices=mean_value_vertices(aug, REGION))
    assert res.feasible, res.reason
    return res


def one_step_error(model, aug, gains, z1, x1h, u, f):
    """Plant (exact T-S, weights from the true link angle) and observer (17) (weights from
    the estimate): the errors before and after one step and the observer's weights."""
    z = np.concatenate([z1, np.zeros(2)])
    mu = sector_weights(z1[LINK])
    zc, z1_next = model.step(mu, z, u, f[:1], f[1:])
    y = model.output(mu, zc, u, f[:1], f[1:])
    x1h_next, _, _, muh = FuzzyObserver(aug, gains, premise_from_estimate).step(x1h, u, y)
    e = x1h - np.concatenate([z1, f])
    return e, x1h_next - np.concatenate([z1_next, f]), muh, (z1_next, x1h_next)


def test_meanvalue_blocks_are_the_simulated_error_dynamics(robot, meanvalue):
    model, aug = robot
    W, P = meanvalue.gains, meanvalue.lyapunov["P"]
    V = mean_value_vertices(aug, REGION)
    blocks, index = lmi_blocks("meanvalue", aug, 0.9, {"P": P, "L": P @ W}, vertices=V)
    rng = np.random.default_rng(7)
    for _ in range(50):
        z1 = np.concatenate([rng.uniform(-1, 1, 1), rng.uniform(-REGION, REGION, 1),
                             rng.uniform(-1, 1, 2)])
        x1h = np.concatenate([z1, rng.uniform(-0.5, 0.5, 2)]) + rng.normal(size=6) * 0.3
        x1h[LINK] = rng.uniform(-REGION, REGION)
        f, u = rng.uniform(-0.5, 0.5, 2), rng.uniform(-1, 1, 1)
        e, e_next, muh, _ = one_step_error(model, aug, W, z1, x1h, u, f)
        # the mean value cos(xi): (sin thl_hat - sin thl) / (thl_hat - thl)
        s = (math.sin(x1h[LINK]) - math.sin(z1[LINK])) / e[LINK]
        assert math.cos(REGION) - 1e-12 <= s <= 1.0
        lam = (s - 1.0) / (math.cos(REGION) - 1.0)  # weight of vertex 0 (s = cos REGION)
        A = (1 - lam) * V[1] + lam * V[0] - np.einsum("j,jab->ab", muh, W) @ aug.Tt[0]
        # one step of floating point on O(1) numbers: 1e-9 relative to |e|
        np.testing.assert_allclose(e_next, A @ e, atol=1e-9 * np.abs(e).max())
        weights = np.array([(lam if v == 0 else 1 - lam) * muh[j] for v, j, _ in index])
        # blocks of (v, j, h): h runs over both rules, Tt common: each (v, j) twice
        mix = np.einsum("k,kab->ab", weights, blocks) / aug.q
        want = contraction((P @ A)[None], P, 0.9)[0]
        np.testing.assert_allclose(mix, want, atol=1e-9 * np.abs(want).max())


def test_meanvalue_gains_decay_at_least_as_certified(robot, meanvalue):
    """Along a swing inside the region, V = e' P e contracts by the certified b each step."""
    model, aug = robot
    W = meanvalue.gains
    cert = certified_decay(aug, W, mean_value_vertices(aug, REGION), region=REGION)
    assert cert.certified and cert.decay <= 0.9 + 1e-3
    P, b = cert.lyapunov, cert.decay
    T = model.sample_time
    z1, f = np.array([0.0, 1.0, 0.0, 0.0]), np.array([0.3, 0.05])
    # small: the gains amplify the first steps' error about 30-fold in the Euclidean norm
    # (V contracts in the P norm), and the estimate must stay in the region
    e0 = 1e-3 * np.array([0.2, 1.0, 0.2, 0.2, -0.5, 0.2])
    x1h = np.concatenate([z1, f]) + e0
    for k in range(400):
        # plant and estimate in the region: the certificate applies to this step
        assert abs(z1[LINK]) <= REGION and abs(x1h[LINK]) <= REGION, k
        u = np.array([0.3 * math.sin(2.0 * k * T)])
        e, e_next, _, (z1, x1h) = one_step_error(model, aug, W, z1, x1h, u, f)
        if np.abs(e).max() < 1e-9:  # e = x1h - x1 is now rounding of O(1) states
            break
        # floating point only (P's condition ~1e4): 1e-9 relative
        assert e_next @ P @ e_next <= b**2 * (e @ P @ e) * (1 + 1e-9), k
    assert k < 399, "the error should reach rounding level well within 400 steps"


def test_certify_returns_the_known_decay_of_normal_vertices():
    """Gains 0, symmetric vertex matrices: P = I is optimal, the best decay is
    max_v rho(V_v) exactly; the bisection lands within its tolerance above it."""
    aug = augmented_model(random_model(3, q=2))
    rng = np.random.default_rng(0)
    V = []
    for rho in (0.6, 0.8):
        S = rng.normal(size=(aug.n1, aug.n1))
        S = S + S.T
        V.append(rho * S / np.max(np.abs(np.linalg.eigvalsh(S))))
    cert = certified_decay(aug, np.zeros((aug.q, aug.n1, aug.p)), np.stack(V), tol=1e-4)
    assert cert.certified
    assert cert.lower_bound == pytest.approx(0.8, abs=1e-12)
    # the margin (1e-4 with P >= I) costs at most ~1e-4 on b; the bisection 1e-4
    assert 0.8 <= cert.decay <= 0.8 + 3e-4


def test_certify_says_so_for_uncertifiable_gains():
    aug = augmented_model(random_model(3, q=2))
    n1 = aug.n1
    zero_gains = np.zeros((aug.q, n1, aug.p))
    unstable = np.eye(n1)[None] * 1.01
    cert = certified_decay(aug, zero_gains, unstable)
    assert not cert.certified and cert.decay is None and "spectral radius" in cert.reason
    # each vertex nilpotent (rho = 0), but A1 A2 has rho 4: no common quadratic P exists
    A1, A2 = np.zeros((n1, n1)), np.zeros((n1, n1))
    A1[0, 1], A2[1, 0] = 2.0, 2.0
    cert = certified_decay(aug, zero_gains, np.stack([A1, A2]))
    assert not cert.certified and "no common quadratic Lyapunov matrix" in cert.reason
    json_ready = cert.to_dict()
    assert json_ready["certified"] is False and json_ready["lyapunov"] is None


def test_largest_region_is_monotone_with_decay(robot, meanvalue):
    _, aug = robot
    fast = largest_certified_region(aug, meanvalue.gains, vertices_of_region(aug), 0.9,
                                    region_max=math.pi, tol=1e-2)
    slow = largest_certified_region(aug, meanvalue.gains, vertices_of_region(aug), 0.99,
                                    region_max=math.pi, tol=1e-2)
    assert fast.certified and fast.region >= REGION - 1e-2  # designed for pi/2 at 0.9
    assert slow.region >= fast.region


def test_meanvalue_refuses_models_without_the_structure(robot):
    params = RobotParameters.from_mujoco(mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF)))
    zoh = augmented_model(robot_ts_model(params, discretisation="zoh"))
    with pytest.raises(BadInputError, match="zoh"):
        check_mean_value_structure(zoh)
    _, aug = robot
    with pytest.raises(ValueError, match=r"^vertices:"):
        synthesize(aug, "meanvalue", 0.9)
    with pytest.raises(BadInputError, match="region_rad"):
        mean_value_vertices(aug, 4.0)


def test_region_check_reports_the_first_exit_after_the_transient():
    from testbed.robot.certificates import region_check

    t = np.arange(10) * 0.5
    thl = np.array([2.0, 0.1, 0.2, 0.3, 0.2, 0.1, 1.7, 0.0, 0.0, 0.0])
    est = np.zeros(10)
    est[8] = -1.6
    # t = 0 is inside the transient (after_s = 0.5): the exit at t = 3.0 is the first
    assert region_check(t, thl, est, region_rad=1.5, after_s=0.5) == {
        "certified_region_ok": False, "left_region_at_s": 3.0}
    assert region_check(t, thl, est, region_rad=2.5, after_s=0.0) == {
        "certified_region_ok": True, "left_region_at_s": None}
    est[8] = -2.6  # the estimate alone leaving counts too
    assert region_check(t, thl, est, region_rad=2.5, after_s=0.0)["left_region_at_s"] == 4.0
