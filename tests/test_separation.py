"""Methods ``separation`` and ``kalman_gains`` (docs/method.md section 12).

The certificate is checked at the returned point by assembling its blocks, and the bounds
it certifies are checked on the observer's own model: the error dynamics ``e+ = psi e -
G_f d + W v`` are simulated with fault steps under time-varying rule weights, and the
cross-coupling energy and peak, the own error's decay and the frozen-rule H2 noise gain
are measured against the certified gains.  No timing is asserted (benchmarks/).
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.linalg
from model_factory import random_model

from observer import (
    DescriptorTSModel,
    ParameterError,
    augmented_model,
    lmi_blocks,
    synthesize,
)
from observer.lmi.kalman_gains import KalmanNoise, kalman_gains
from observer.lmi.separation import SeparationWeights, channels
from observer.lmi.separation_solve import design_separation

MARGIN = 1e-4
BETA = 0.9
WEIGHTS = {"cross": (1.0, 1.0), "speed": 0.05, "rate": 0.95, "noise": 0.1,
           "fault_scale": (1.0, 0.5), "noise_std": (0.1, 0.1, 0.1), "refine": 3}


def near_model(seed: int = 5, spread: float = 0.05) -> DescriptorTSModel:
    """Two close rules (they differ in the algebraic rows' ``A21`` only), an actuator and a
    sensor fault, three outputs: ``n1 = 3 + 2``."""
    base = random_model(seed, q=1, r=3, n_alg=1, m=1, p=3, n_a=1, n_s=1, stable_scale=0.8)
    rng = np.random.default_rng(seed + 100)
    A = np.repeat(base.A, 2, axis=0)
    A[:, 3:, :3] += spread * rng.normal(size=(2, 1, 3))
    return DescriptorTSModel.from_matrices(base.E, A, base.B[0], base.C[0], Fa=base.Fa[0],
                                           Fs=base.Fs[0])


@pytest.fixture(scope="module")
def aug():
    return augmented_model(near_model())


@pytest.fixture(scope="module")
def design(aug):
    d = design_separation(aug, BETA, WEIGHTS, margin=MARGIN)
    assert d.feasible, d.problems
    return d


# ------------------------------------------------------------- the returned point
def test_certificate_holds_at_the_returned_point(aug, design):
    """Every block of the certificate (the decay blocks at ``P >= I``, each channel's
    dissipation inequality, the noise bound), assembled at the point by the registry's
    ``lmi_blocks``, is below ``-margin / 2``; so are the ``decay`` family's own blocks."""
    P = design.point["P"]
    assert np.linalg.eigvalsh(P)[0] >= 1.0 - 1e-9
    blocks, _ = lmi_blocks("separation", aug, BETA, design.point, options=WEIGHTS)
    assert np.linalg.eigvalsh(blocks)[:, -1].max() <= -MARGIN / 2
    decay, _ = lmi_blocks("decay", aug, BETA, {"P": P, "L": P @ design.gains})
    assert np.linalg.eigvalsh(decay)[:, -1].max() <= -MARGIN / 2
    for c in design.channels:
        assert np.linalg.eigvalsh(design.point[f"P_{c.name}"])[0] > 0


def test_a_perturbed_point_is_refused(aug, design):
    """The same assembly refutes a point whose channel matrix is halved (the check can
    fail)."""
    bad = {**design.point, "P_cross_1": 0.5 * design.point["P_cross_1"]}
    blocks, _ = lmi_blocks("separation", aug, BETA, bad, options=WEIGHTS)
    assert np.linalg.eigvalsh(blocks)[:, -1].max() > -MARGIN / 2


def test_gains_decay_at_the_certified_rate(aug, design):
    """``rho(Qt_j - W_j Tt_h) <= b`` for every pair, a necessary consequence."""
    for j in range(aug.q):
        for h in range(aug.q):
            psi = aug.Qt[j] - design.gains[j] @ aug.Tt[h]
            assert np.abs(np.linalg.eigvals(psi)).max() <= BETA + 1e-9


def test_refinement_never_raises_the_objective(design):
    obj = design.objectives
    assert len(obj) >= 1
    assert all(b <= a * (1 + 1e-9) for a, b in itertools.pairwise(obj))
    assert design.objective == pytest.approx(obj[-1])


# ------------------------------------------------- the bounds on the own model
def error_run(aug, W, fault: int, weights_seq: np.ndarray, plants=None) -> np.ndarray:
    """``e`` after a unit change of fault ``fault`` at k = 0 (zero error before it):
    ``e_0 = -G_f d``, ``e+ = (A_k - sum_j mu_jk W_j Tt) e`` with the rule weights of
    ``weights_seq`` (N, q) and ``A_k = sum_j mu_jk Qt_j`` (or the given ``plants`` (N, n1,
    n1)): the system the certificate covers."""
    e = np.zeros(aug.n1)
    e[aug.r + fault] = -1.0
    out = np.empty((weights_seq.shape[0], aug.n1))
    for k, mu in enumerate(weights_seq):
        out[k] = e
        A = np.tensordot(mu, aug.Qt, 1) if plants is None else plants[k]
        Wk = np.tensordot(mu, W, 1)
        Tk = np.tensordot(mu, aug.Tt, 1)
        e = (A - Wk @ Tk) @ e
    return out


def random_weights(q: int, n: int, seed: int) -> np.ndarray:
    """Convex weights that jump every sample (the worst for a common Lyapunov function)."""
    mu = np.random.default_rng(seed).dirichlet(np.ones(q) * 0.3, size=n)
    return mu


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cross_coupling_energy_and_peak_are_below_the_certified_gain(aug, design, seed):
    """A step of fault ``i`` (in ``fault_scale`` units): the other fault's error energy is
    at most ``g_cross_i^2`` and its peak at most ``g_cross_i`` (measured, not restated)."""
    scale = np.asarray(design.weights.fault_scale)
    mu = random_weights(aug.q, 400, seed)
    for i in range(aug.n_f):
        run = error_run(aug, design.gains, i, mu) * scale[i]  # a step of one unit
        other = np.delete(run[:, aug.r:], i, axis=1) / np.delete(scale, i)
        energy = float(np.sum(other**2))
        g = design.bounds[f"cross_{i}"]
        assert energy <= g**2
        assert np.abs(other).max() <= g
        assert energy > 1e-12  # the check is not vacuous: the channels do couple


def test_own_error_decays_within_its_certified_envelope(aug, design):
    """``|e_i,k| <= g_own,i r^k`` for a unit step of fault ``i`` (``k`` from the step; the
    scale cancels: step and error in the same unit)."""
    r = design.weights.rate
    mu = random_weights(aug.q, 300, 7)
    for i in range(aug.n_f):
        own = error_run(aug, design.gains, i, mu)[:, aug.r + i]  # in units of scale[i]
        k = np.arange(own.size) + 1
        assert np.all(np.abs(own) <= design.bounds[f"own_{i}"] * r**k + 1e-12)


def test_frozen_rule_noise_gain_is_below_the_certified_one(aug, design):
    """For each frozen pair ``(j, h)`` the exact H2 norm from the noise (std
    ``noise_std``) to the fault errors (in ``fault_scale`` units) is below ``g_noise``."""
    w = design.weights
    Rh = np.diag(w.noise_std)
    Cz = np.eye(aug.n1)[aug.r:] / np.asarray(w.fault_scale)[:, None]
    g = design.bounds["noise"]
    for j in range(aug.q):
        for h in range(aug.q):
            psi = aug.Qt[j] - design.gains[j] @ aug.Tt[h]
            X = scipy.linalg.solve_discrete_lyapunov(psi.T, Cz.T @ Cz)
            h2 = float(np.trace(Rh @ design.gains[j].T @ X @ design.gains[j] @ Rh))
            assert h2 <= g**2


def test_weights_on_a_channel_lower_its_bound(aug):
    """More weight on fault 2's cross channel gives it a smaller certified gain (the
    objective does act on what it weighs)."""
    light = design_separation(aug, BETA, {**WEIGHTS, "cross": (1.0, 0.01), "refine": 0})
    heavy = design_separation(aug, BETA, {**WEIGHTS, "cross": (1.0, 100.0), "refine": 0})
    assert light.feasible and heavy.feasible
    assert heavy.bounds["cross_1"] < light.bounds["cross_1"]


# ------------------------------------------------------ the mean-value region
def test_bounds_hold_on_stated_vertices(aug):
    """With vertices ``Qt(s_v)`` the decay blocks of ``meanvalue`` hold at the point and the
    cross bound holds for a plant matrix moving in their hull."""
    V = np.stack([aug.Qt[0], aug.Qt[1], 0.5 * (aug.Qt[0] + aug.Qt[1])
                  + 0.02 * np.eye(aug.n1)])
    d = design_separation(aug, BETA, {**WEIGHTS, "refine": 1}, vertices=V)
    assert d.feasible, d.problems
    P = d.lyapunov["P"]
    mv, _ = lmi_blocks("meanvalue", aug, BETA, {"P": P, "L": P @ d.gains}, vertices=V)
    assert np.linalg.eigvalsh(mv)[:, -1].max() <= -MARGIN / 2
    rng = np.random.default_rng(3)
    lam = rng.dirichlet(np.ones(len(V)), size=300)
    plants = np.tensordot(lam, V, 1)
    mu = random_weights(aug.q, 300, 4)
    scale = np.asarray(d.weights.fault_scale)
    run = error_run(aug, d.gains, 1, mu, plants) * scale[1]
    other = run[:, aug.r] / scale[0]
    assert float(np.sum(other**2)) <= d.bounds["cross_1"] ** 2


# ------------------------------------------------------------- the weights
@pytest.mark.parametrize("bad", [
    {"crosss": 1.0}, {"cross": -1.0}, {"cross": (1.0, 2.0, 3.0)}, {"rate": 1.5},
    {"fault_scale": (1.0, 0.0)}, {"noise_std": (1.0,)}, {"refine": -1}, {"refine": 1.5},
    {"cross": "heavy"}, {"speed": None}, {"noise": [[1.0]]},
])
def test_bad_weights_name_the_field(aug, bad):
    with pytest.raises(ParameterError, match="weights"):
        SeparationWeights.from_mapping(bad).checked(aug, BETA)


def test_bad_vertices_are_refused(aug):
    with pytest.raises(ParameterError, match="vertices"):
        design_separation(aug, BETA, WEIGHTS, vertices=np.zeros((2, 3, 3)))


def test_channels_follow_the_weights(aug):
    w = SeparationWeights.from_mapping({"cross": (1.0, 0.0), "speed": 0.0}).checked(aug, BETA)
    assert [c.name for c in channels(aug, w)] == ["cross_0"]


def test_synthesize_answers_for_separation(aug):
    r = synthesize(aug, "separation", BETA, options={**WEIGHTS, "refine": 1})
    assert r.feasible and r.method == "separation"
    assert r.achieved_decay <= BETA
    assert any(f.startswith("certified cross_1") for f in r.findings)


# ---------------------------------------------------------------- kalman_gains
def test_kalman_gains_solve_each_rules_riccati_equation(aug):
    """``W_j`` is the predictor gain of the DARE of rule ``j``: the Riccati residual of the
    covariance it implies is zero, and with ``alpha`` every eigenvalue lies within it."""
    Q = np.diag([1e-2] * aug.r + [1.0] * aug.n_f)
    R = 1e-2 * np.eye(aug.p)
    for alpha in (None, 0.8):
        W = kalman_gains(aug, KalmanNoise(Q, R, alpha))
        a = 1.0 if alpha is None else alpha
        for j in range(aug.q):
            A, C = aug.Qt[j] / a, aug.Tt[j]
            S = scipy.linalg.solve_discrete_are(A.T, C.T, Q, R)
            resid = A @ S @ A.T - S + Q - A @ S @ C.T @ np.linalg.solve(
                C @ S @ C.T + R, C @ S @ A.T)
            assert np.abs(resid).max() <= 1e-8 * np.abs(S).max()
            np.testing.assert_allclose(W[j] / a, A @ S @ C.T @ np.linalg.inv(
                C @ S @ C.T + R), rtol=1e-12, atol=1e-14)
            assert np.abs(np.linalg.eigvals(aug.Qt[j] - W[j] @ C)).max() < a


def test_kalman_gains_are_certified_afterwards(aug):
    """The result's ``P`` makes the decay blocks at ``L = P W`` negative definite."""
    noise = {"process": np.diag([1e-2] * aug.r + [1.0] * aug.n_f),
             "measurement": 1e-2 * np.eye(aug.p), "alpha": 0.8}
    r = synthesize(aug, "kalman_gains", BETA, options=noise)
    assert r.feasible, r.reason
    P = r.lyapunov["P"]
    blocks, _ = lmi_blocks("kalman_gains", aug, BETA, {"P": P, "L": P @ r.gains})
    assert np.linalg.eigvalsh(blocks)[:, -1].max() <= -MARGIN / 2
    slow = synthesize(aug, "kalman_gains", 0.3, options=noise)  # faster than the gains
    assert not slow.feasible and "certifies decay 0.3" in slow.reason


@pytest.mark.parametrize("bad", [None, {"process": np.eye(2)},
                                 {"process": -np.eye(5), "measurement": np.eye(3)},
                                 {"process": np.eye(5), "measurement": np.zeros((3, 3))},
                                 {"process": np.eye(5), "measurement": np.eye(3), "alpha": 2}])
def test_kalman_gains_refuse_bad_noise(aug, bad):
    with pytest.raises(ParameterError, match="options"):
        synthesize(aug, "kalman_gains", BETA, options=bad)


# ---------------------------------------------------------------------- the robot
def test_robot_separation_lowers_the_cross_coupling_of_decay(robot_aug):
    """On the robot's own model, at the same decay rate, the certified ``separation`` gains
    couple a link-angle sensor step into the actuator-fault estimate less than the
    ``decay`` gains do (peak of the impulse response, measured)."""
    aug = robot_aug[1]
    weights = {"cross": (1.0, 1.0), "fault_scale": (0.3, 0.05), "refine": 2}
    sep = design_separation(aug, 0.95, weights)
    dec = synthesize(aug, "decay", 0.95)
    assert sep.feasible and dec.feasible
    mu = random_weights(aug.q, 300, 11)
    peaks = [np.abs(error_run(aug, W, 1, mu)[:, aug.r]).max() for W in (sep.gains, dec.gains)]
    assert peaks[0] < peaks[1]
    scale = np.asarray(weights["fault_scale"])
    assert peaks[0] * scale[1] / scale[0] <= sep.bounds["cross_1"]


def test_the_cache_keys_the_options(aug, tmp_path):
    """Through :func:`observer.cache.cached_synthesize` two weightings are two entries (no
    design is served for another's weights), and the same weighting is read back."""
    from observer.cache import SynthesisCache, cached_synthesize

    cache = SynthesisCache(tmp_path, enabled=True)
    one = {**WEIGHTS, "refine": 0}
    other = {**one, "cross": (1.0, 100.0)}
    a = cached_synthesize(aug, "separation", BETA, cache=cache, options=one)
    b = cached_synthesize(aug, "separation", BETA, cache=cache, options=other)
    again = cached_synthesize(aug, "separation", BETA, cache=cache, options=one)
    assert (cache.misses, cache.hits) == (2, 1)
    assert not np.array_equal(a.gains, b.gains)
    np.testing.assert_array_equal(again.gains, a.gains)
