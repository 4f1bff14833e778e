"""LMI synthesis: the assembled blocks against the paper's (28)-(31), (38)-(40) and
docs/method.md section 7 built independently here, the verdicts on the robot, and the
self-check of the solver's answer."""

from __future__ import annotations

import json

import cvxpy as cp
import numpy as np
import pytest
import scipy.linalg
from model_factory import random_model

import observer.synthesis_solve as synthesis_solve
from observer import FuzzyObserver, SynthesisError, augmented_model, lmi_blocks, synthesize
from testbed.robot.premise import premise_from_estimate, sector_ok, sector_weights

# Blocks are sums of a few products of O(1)-O(10) matrices: agreement to 1e-10 relative
# to the largest entry leaves ~4 orders of magnitude above double rounding.
RTOL = 1e-10


def assert_close(actual, expected, rtol=RTOL):
    scale = 1.0 + np.abs(expected).max(initial=0.0)
    np.testing.assert_allclose(actual, expected, rtol=0.0, atol=rtol * scale)


def spd(rng, n):
    G = rng.normal(size=(n, n))
    return G @ G.T + 0.5 * np.eye(n)


def random_values(method, aug, rng):
    n1, p, q = aug.n1, aug.p, aug.q
    L = rng.normal(size=(q, n1, p))
    if method == "paper":
        return {"Y1": spd(rng, n1), "Y2": spd(rng, n1), "L": L}
    values = {"P": spd(rng, n1), "L": L}
    if method == "l2":
        values["kappa2"] = np.array([[rng.uniform(0.5, 3.0)]])
    return values


MODELS = [
    {"seed": 1, "q": 2},
    {"seed": 2, "q": 3, "r": 2, "n_alg": 1, "m": 2, "p": 2, "n_a": 1, "n_s": 1,
     "feedthrough": True},
    {"seed": 3, "q": 1, "r": 2, "n_alg": 2, "m": 1, "p": 2, "n_a": 0, "n_s": 1},
    {"seed": 4, "q": 2, "r": 3, "n_alg": 1, "m": 0, "p": 3, "n_a": 1, "n_s": 1,
     "feedthrough": True},
]


@pytest.fixture(scope="module", params=MODELS, ids=lambda s: f"seed{s['seed']}")
def rand_aug(request):
    return augmented_model(random_model(**request.param))


@pytest.fixture(scope="module")
def robot_decay(robot_aug):
    return synthesize(robot_aug[1], "decay", 0.9)


@pytest.fixture(scope="module")
def robot_l2(robot_aug):
    return synthesize(robot_aug[1], "l2", 0.9)


# ------------------------------------------------------------ blocks: the paper (31)
def paper_lambda(aug, beta, Y1, Y2, L, i, j, h):
    """lambda_ijh of eq. (38), from Omega, Lambda (30) and psi, Theta, Xi (28)."""
    Qt, Rt, Tt, U = aug.Qt, aug.Rt, aug.Tt, aug.U
    n1, m = aug.n1, aug.m
    W = np.linalg.solve(Y1, L)  # W_j = Y1^-1 L_j (eq. 33)
    psi = Qt[j] - W[j] @ Tt[h]
    theta = W[j] @ (Tt[i] - Tt[h]) - (Qt[i] - Qt[j])
    xi = W[j] @ (U[i] - U[h]) - (Rt[i] - Rt[j])
    Omega = np.block([[psi, theta], [np.zeros((n1, n1)), Qt[i]]])
    Lam = np.vstack([xi, Rt[i]])
    Y = scipy.linalg.block_diag(Y1, Y2)
    lam = np.block([
        [Omega.T @ Y @ Omega - beta**2 * Y, Omega.T @ Y @ Lam],
        [Lam.T @ Y @ Omega, Lam.T @ Y @ Lam],
    ])
    # The expansion (39)-(40), written out term by term, must say the same.
    sig = {
        (0, 0): psi.T @ Y1 @ psi - beta**2 * Y1,
        (1, 0): theta.T @ Y1 @ psi,
        (1, 1): theta.T @ Y1 @ theta + Qt[i].T @ Y2 @ Qt[i] - beta**2 * Y2,
        (2, 0): xi.T @ Y1 @ psi,
        (2, 1): xi.T @ Y1 @ theta + Rt[i].T @ Y2 @ Qt[i],
        (2, 2): xi.T @ Y1 @ xi + Rt[i].T @ Y2 @ Rt[i],
    }
    cuts = [0, n1, 2 * n1, 2 * n1 + m]
    for (a, b), value in sig.items():
        assert_close(lam[cuts[a]:cuts[a + 1], cuts[b]:cuts[b + 1]], value)
    return lam


def test_paper_blocks_schur_complement_is_lambda_38(rand_aug):
    aug = rand_aug
    rng = np.random.default_rng(100 + aug.n1)
    beta = 0.73
    v = random_values("paper", aug, rng)
    blocks, index = lmi_blocks("paper", aug, beta, v)
    n1, m, q = aug.n1, aug.m, aug.q
    s0 = 2 * n1 + m
    assert blocks.shape == (q**3, s0 + n1, s0 + n1)
    assert sorted(map(tuple, index)) == [
        (i, j, h) for i in range(q) for j in range(q) for h in range(q)
    ]
    for blk, (i, j, h) in zip(blocks, index, strict=True):
        assert_close(blk[s0:, s0:], -v["Y1"])  # the -Y1 corner of (31)
        schur = blk[:s0, :s0] - blk[:s0, s0:] @ np.linalg.solve(blk[s0:, s0:], blk[s0:, :s0])
        # One solve with a random SPD Y1 (condition ~1e2-1e3): relative 1e-9.
        assert_close(schur, paper_lambda(aug, beta, v["Y1"], v["Y2"], v["L"], i, j, h),
                     rtol=1e-9)


# ------------------------------------------------------- blocks: decay and l2 (sec. 7)
def test_decay_blocks_match_direct_formula(rand_aug):
    aug = rand_aug
    rng = np.random.default_rng(200 + aug.n1)
    beta = 0.81
    v = random_values("decay", aug, rng)
    P, L = v["P"], v["L"]
    blocks, index = lmi_blocks("decay", aug, beta, v)
    q = aug.q
    assert sorted(map(tuple, index)) == [(0, j, h) for j in range(q) for h in range(q)]
    for blk, (_, j, h) in zip(blocks, index, strict=True):
        A = P @ aug.Qt[j] - L[j] @ aug.Tt[h]
        assert_close(blk, np.block([[-beta**2 * P, A.T], [A, -P]]))


def test_l2_blocks_match_direct_formula(rand_aug):
    aug = rand_aug
    rng = np.random.default_rng(300 + aug.n1)
    beta = 0.9
    v = random_values("l2", aug, rng)
    P, L, k2 = v["P"], v["L"], v["kappa2"][0, 0]
    Qt, Rt, Tt, U = aug.Qt, aug.Rt, aug.Tt, aug.U
    n1, nw = aug.n1, aug.n1 + aug.m
    blocks, index = lmi_blocks("l2", aug, beta, v)
    assert blocks.shape == (aug.q**3, 2 * n1 + nw, 2 * n1 + nw)
    for blk, (i, j, h) in zip(blocks, index, strict=True):
        A = P @ Qt[j] - L[j] @ Tt[h]
        PG = np.hstack([L[j] @ (Tt[i] - Tt[h]) - P @ (Qt[i] - Qt[j]),
                        L[j] @ (U[i] - U[h]) - P @ (Rt[i] - Rt[j])])
        want = np.block([
            [-beta**2 * P, np.zeros((n1, nw)), A.T],
            [np.zeros((nw, n1)), -k2 * np.eye(nw), PG.T],
            [A, PG, -P],
        ])
        assert_close(blk, want)


# ---------------------------------------------------- blocks: symmetry and affinity
@pytest.mark.parametrize("relaxation", ["none", "tanaka-wang"])
@pytest.mark.parametrize("method", ["paper", "decay", "l2"])
def test_blocks_are_symmetric_and_affine(rand_aug, method, relaxation):
    aug = rand_aug
    rng = np.random.default_rng(400)
    v1, v2 = random_values(method, aug, rng), random_values(method, aug, rng)
    beta = 0.6
    b1, idx1 = lmi_blocks(method, aug, beta, v1, relaxation)
    b2, idx2 = lmi_blocks(method, aug, beta, v2, relaxation)
    np.testing.assert_array_equal(idx1, idx2)
    assert_close(b1, np.swapaxes(b1, 1, 2))
    for a in (0.3, 1.7, -0.4):  # affine, not only convex: a outside [0, 1] as well
        mix = {k: a * v1[k] + (1 - a) * v2[k] for k in v1}
        bm, _ = lmi_blocks(method, aug, beta, mix, relaxation)
        assert_close(bm, a * b1 + (1 - a) * b2)


@pytest.mark.parametrize("method", ["paper", "decay", "l2"])
def test_tanaka_wang_blocks_are_gamma_jj_and_gamma_jh_plus_gamma_hj(rand_aug, method):
    aug = rand_aug
    v = random_values(method, aug, np.random.default_rng(500))
    full, idx_full = lmi_blocks(method, aug, 0.7, v, "none")
    tw, idx_tw = lmi_blocks(method, aug, 0.7, v, "tanaka-wang")
    gamma = {tuple(ix): blk for ix, blk in zip(idx_full.tolist(), full, strict=True)}
    irange = range(aug.q) if method != "decay" else [0]
    assert sorted(map(tuple, idx_tw)) == [
        (i, j, h) for i in irange for j in range(aug.q) for h in range(j, aug.q)
    ]
    for blk, (i, j, h) in zip(tw, idx_tw.tolist(), strict=True):
        want = gamma[(i, j, j)] if j == h else gamma[(i, j, h)] + gamma[(i, h, j)]
        assert_close(blk, want)


def test_lmi_blocks_rejects_unknown_method_and_relaxation(rand_aug):
    v = random_values("decay", rand_aug, np.random.default_rng(0))
    with pytest.raises(ValueError, match="method"):
        lmi_blocks("lyapunov", rand_aug, 0.9, v)
    with pytest.raises(ValueError, match="relaxation"):
        lmi_blocks("decay", rand_aug, 0.9, v, "sos")


# ----------------------------------------------------------- the paper's theorem (31)
INPUT_SENTENCE = "belongs to the input u_k"
EIGEN_SENTENCE = "has an eigenvalue 1 for each of the"


def unit_eigenvalue_counts(aug):
    return [int(np.sum(np.isclose(np.abs(np.linalg.eigvals(Q)), 1.0, atol=1e-9)))
            for Q in aug.Qt]


@pytest.mark.parametrize("beta", [0.5, 0.9])
def test_paper_theorem_is_infeasible_for_the_robot(robot_aug, beta):
    _, aug = robot_aug
    res = synthesize(aug, "paper", beta)
    assert not res.feasible and res.gains is None
    assert INPUT_SENTENCE in res.reason and "m = 1 input(s)" in res.reason
    assert EIGEN_SENTENCE in res.reason and "2 fault channel(s)" in res.reason
    assert f"beta = {beta:g}" in res.reason
    # Rule 1 (no gravity stiffness) has one more eigenvalue 1 than the two fault channels.
    counts = unit_eigenvalue_counts(aug)
    assert counts[0] == 3 and counts[1] == 2
    for rule, count in enumerate(counts, start=1):
        assert f"rule {rule}: rho(Qt_i) = 1 with {count} eigenvalue(s) of modulus 1" in res.reason


def test_paper_theorem_is_infeasible_for_random_models_with_a_fault():
    for seed in (1, 2):
        aug = augmented_model(random_model(seed, q=2, n_a=1, n_s=0))
        res = synthesize(aug, "paper", 0.9)
        assert not res.feasible and res.gains is None
        assert INPUT_SENTENCE in res.reason and EIGEN_SENTENCE in res.reason
        assert "1 fault channel(s)" in res.reason


def test_paper_reason_without_inputs_keeps_only_the_eigenvalue_sentence():
    aug = augmented_model(random_model(5, q=2, m=0, n_a=1, n_s=1))
    assert aug.m == 0
    res = synthesize(aug, "paper", 0.9)
    assert not res.feasible
    assert INPUT_SENTENCE not in res.reason and "u_k" not in res.reason
    assert EIGEN_SENTENCE in res.reason and "2 fault channel(s)" in res.reason


def test_paper_theorem_is_feasible_without_input_and_fault():
    """Positive control: with m = 0, n_f = 0 and stable rules neither obstruction exists,
    and the same code finds and verifies a certificate."""
    aug = augmented_model(random_model(0, q=2, r=3, n_alg=1, m=0, p=2, n_a=0, n_s=0,
                                       stable_scale=0.5))
    res = synthesize(aug, "paper", 0.9)
    assert res.feasible, res.reason
    assert res.reason is None
    Y1, Y2 = res.lyapunov["Y1"], res.lyapunov["Y2"]
    blocks, _ = lmi_blocks("paper", aug, 0.9, {"Y1": Y1, "Y2": Y2, "L": Y1 @ res.gains})
    assert np.linalg.eigvalsh(blocks)[:, -1].max() <= -res.margin / 2
    assert res.achieved_decay < 0.9


# ------------------------------------------------------------------------ decay
def psi_radii(aug, W):
    q = aug.q
    return np.array([[np.max(np.abs(np.linalg.eigvals(aug.Qt[j] - W[j] @ aug.Tt[h])))
                      for h in range(q)] for j in range(q)])


def test_decay_on_the_robot_at_0_9_is_a_verified_certificate(robot_aug, robot_decay):
    _, aug = robot_aug
    res = robot_decay
    assert res.feasible, res.reason
    assert res.reason is None and res.status in ("optimal", "optimal_inaccurate")
    W, P = res.gains, res.lyapunov["P"]
    assert W.shape == (aug.q, aug.n1, aug.p)
    radii = psi_radii(aug, W)
    assert np.all(radii < 0.9)
    assert_close(res.psi_radii, radii, rtol=1e-9)
    assert res.achieved_decay == pytest.approx(radii.max(), rel=1e-9)
    # P >= I was asked; allow the interior-point solver's feasibility tolerance (1e-8).
    assert np.linalg.eigvalsh(P)[0] >= 1.0 - 1e-6
    blocks, _ = lmi_blocks("decay", aug, 0.9, {"P": P, "L": P @ W})
    worst = np.linalg.eigvalsh(blocks)[:, -1].max()
    assert worst <= -res.margin / 2
    assert res.max_block_eigenvalue == pytest.approx(worst, rel=1e-6, abs=1e-12)
    # What the certificate means: V = e' P e contracts by beta for every convex blend of
    # the psi_jh (the observer's weights are unknown in advance).
    Ph = scipy.linalg.sqrtm(P).real
    Phi = np.linalg.inv(Ph)
    rng = np.random.default_rng(600)
    for _ in range(20):
        mu = rng.dirichlet(np.ones(aug.q))
        psi = sum(mu[j] * mu[h] * (aug.Qt[j] - W[j] @ aug.Tt[h])
                  for j in range(aug.q) for h in range(aug.q))
        # sqrtm/inverse of P (condition ~5e4): 1e-6 relative slack on the norm.
        assert np.linalg.norm(Ph @ psi @ Phi, 2) <= 0.9 * (1 + 1e-6)


def test_decay_on_the_robot_at_0_5_is_not_feasible_and_says_why(robot_aug):
    _, aug = robot_aug
    res = synthesize(aug, "decay", 0.5)
    assert not res.feasible and res.gains is None
    assert res.reason and "beta = 0.5" in res.reason
    assert res.status in synthesis_solve.KNOWN_STATUSES


# ------------------------------------------------------------------------ l2 / ISS
def test_l2_on_the_robot_at_0_9(robot_aug, robot_l2):
    _, aug = robot_aug
    res = robot_l2
    assert res.feasible, res.reason
    assert 0.0 < res.kappa < np.inf
    # limsup V <= kappa^2 sup|w|^2 / (1 - b^2) and |gamma1|^2 <= V / lambda_min(P)
    lam_min = np.linalg.eigvalsh(res.lyapunov["P"])[0]
    assert lam_min >= 0.5
    assert res.ultimate_bound_gain == pytest.approx(
        res.kappa / np.sqrt((1 - 0.9**2) * lam_min), rel=1e-12)
    P, W = res.lyapunov["P"], res.gains
    k2 = res.kappa**2
    v = {"P": P, "L": P @ W, "kappa2": np.array([[k2]])}
    blocks, _ = lmi_blocks("l2", aug, 0.9, v)
    assert np.linalg.eigvalsh(blocks)[:, -1].max() <= -res.margin / 2
    assert np.all(psi_radii(aug, W) < 0.9)
    assert np.linalg.eigvalsh(P)[0] >= 1.0 - 1e-6  # P >= I up to solver tolerance


def test_l2_certificate_holds_along_a_run_with_premise_mismatch(robot_aug, robot_l2):
    """Truth: the robot's own Euler T-S model, weights from the TRUE link angle, constant
    faults (Assumption 2 holds); observer (17) with weights from its estimate.

    The certificate says V = e' P e obeys V+ <= beta^2 V + kappa^2 |[X1; u]|^2 at every
    step, hence |e_k|^2 <= V_k <= beta^(2k) V_0 + kappa^2 / (1 - beta^2) sup |w|^2.
    """
    model, aug = robot_aug
    res = robot_l2
    P, b, k2 = res.lyapunov["P"], 0.9, res.kappa**2
    obs = FuzzyObserver(aug, res.gains, premise_from_estimate)
    T = model.sample_time
    N = 1500
    f = np.array([0.3, 0.05])
    z = np.array([0.1, 0.2, 0.0, 0.0, 0.0, 0.0])
    x1h = np.zeros(aug.n1)
    V0 = None
    sup_w2 = 0.0
    errors, mismatch, thl = [], 0.0, []
    for k in range(N):
        t = k * T
        u = np.array([0.5 * np.sin(0.5 * t) + 0.2 * np.sin(1.3 * t)])
        mu = sector_weights(z[1])
        zc, z1_next = model.step(mu, z, u, f[:1], f[1:])
        y = model.output(mu, zc, u, f[:1], f[1:])
        x1 = np.concatenate([zc[:4], f])
        x1h_next, _, _, muh = obs.step(x1h, u, y)
        e, e_next = x1h - x1, x1h_next - np.concatenate([z1_next, f])
        V, V_next = e @ P @ e, e_next @ P @ e_next
        w2 = float(np.concatenate([x1, u]) @ np.concatenate([x1, u]))
        # Floating point only (P has condition ~1e5): 1e-9 relative.
        assert V_next <= (b**2 * V + k2 * w2) * (1 + 1e-9), f"step {k}"
        V0 = V if V0 is None else V0
        sup_w2 = max(sup_w2, w2)
        assert e @ e <= b ** (2 * k) * V0 + k2 / (1 - b**2) * sup_w2 + 1e-12
        mismatch = max(mismatch, np.abs(mu - muh).max())
        errors.append(np.abs(e).max())
        thl.append(zc[1])
        z, x1h = np.concatenate([z1_next, np.zeros(2)]), x1h_next
    assert sector_ok(np.array(thl))
    assert mismatch > 1e-3  # the premise mismatch was exercised
    # Beyond the bound: on the robot the error actually vanishes (the mismatch term is
    # proportional to the error in the link angle).
    assert errors[-1] < 1e-6 * errors[0]


# ------------------------------------------------------------ never trust the solver
def fake_optimal_at_zero(problem, solver, options=None):
    """A solver that 'succeeds' at the origin (what SCS did on the homogeneous LMI)."""
    for var in problem.variables():
        var.value = np.zeros(var.shape)
    problem._status = "optimal"
    return True


# The paper's theorem is only solved where no necessary condition refutes it: no input,
# no fault, stable rules (the positive control below).
SOLVABLE_PAPER = {"seed": 0, "q": 2, "r": 3, "n_alg": 1, "m": 0, "p": 2, "n_a": 0, "n_s": 0,
                  "stable_scale": 0.5}


@pytest.mark.parametrize("method", ["paper", "decay", "l2", "noise"])
def test_optimal_status_at_an_invalid_point_is_infeasible(monkeypatch, method):
    monkeypatch.setattr(synthesis_solve, "run_solver", fake_optimal_at_zero)
    model = random_model(**SOLVABLE_PAPER) if method == "paper" else random_model(2, q=2)
    res = synthesize(augmented_model(model), method, 0.9)
    assert res.status == "optimal"
    assert not res.feasible and res.gains is None and res.kappa is None
    assert "margin" in res.reason and "certificate does not hold" in res.reason
    # At the origin P (or Y1) = 0: the blocks' -b^2 P corner is zero, so no block is
    # negative definite (decay, l2, paper: the whole block is zero; noise keeps its
    # [[0, Cz'], [Cz, -I]] part, largest eigenvalue (sqrt(5) - 1) / 2).
    assert res.max_block_eigenvalue == (0.0 if method != "noise" else
                                        pytest.approx((5**0.5 - 1) / 2))


def test_paper_refuted_by_its_diagnosis_runs_no_solver(monkeypatch):
    def no_solver(problem, solver, options=None):
        raise AssertionError("the diagnosis already answers: no solve expected")

    monkeypatch.setattr(synthesis_solve, "run_solver", no_solver)
    aug = augmented_model(random_model(2, q=8))
    res = synthesize(aug, "paper", 0.5)
    assert not res.feasible and res.solver == "none" and res.status == "infeasible"
    assert INPUT_SENTENCE in res.reason and EIGEN_SENTENCE in res.reason
    assert res.n_blocks == 8**3 and res.block_size == 3 * aug.n1 + aug.m


def test_clarabel_error_falls_back_to_scs(monkeypatch):
    calls = []
    original = cp.Problem.solve

    def solve(self, *args, **kwargs):
        calls.append(kwargs.get("solver"))
        if kwargs.get("solver") == cp.CLARABEL:
            raise cp.error.SolverError("injected failure")
        return original(self, *args, **kwargs)

    monkeypatch.setattr(cp.Problem, "solve", solve)
    aug = augmented_model(random_model(2, q=2))
    res = synthesize(aug, "decay", 0.95)
    assert calls == [cp.CLARABEL, cp.SCS]
    assert res.solver == "SCS"
    # SCS solves this small problem; the answer is verified like any other.
    assert res.feasible, res.reason
    P, W = res.lyapunov["P"], res.gains
    blocks, _ = lmi_blocks("decay", aug, 0.95, {"P": P, "L": P @ W})
    assert np.linalg.eigvalsh(blocks)[:, -1].max() <= -res.margin / 2


def test_every_solver_raising_is_a_synthesis_error(monkeypatch):
    def solve(self, *args, **kwargs):
        raise cp.error.SolverError("injected failure")

    monkeypatch.setattr(cp.Problem, "solve", solve)
    with pytest.raises(SynthesisError, match="every solver"):
        synthesize(augmented_model(random_model(2, q=2)), "decay", 0.9)


# ------------------------------------------------------------------ result and args
def test_to_dict_is_json_serialisable(robot_aug, robot_decay, robot_l2):
    infeasible = synthesize(robot_aug[1], "paper", 0.5)
    for res in (robot_decay, robot_l2, infeasible):
        d = res.to_dict()
        back = json.loads(json.dumps(d, allow_nan=False))
        assert back["feasible"] == res.feasible and back["reason"] == res.reason
        if res.gains is not None:
            np.testing.assert_array_equal(np.array(back["gains"]), res.gains)
        assert back["n_blocks"] == res.n_blocks > 0
    assert robot_l2.to_dict()["kappa"] == robot_l2.kappa


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"beta": 0.0}, "beta"),
        ({"beta": 1.0}, "beta"),
        ({"beta": -0.3}, "beta"),
        ({"beta": float("nan")}, "beta"),
        ({"method": "lyapunov"}, "method"),
        ({"margin": 0.0}, "margin"),
        ({"margin": -1e-3}, "margin"),
        ({"margin": float("nan")}, "margin"),
        ({"relaxation": "sos"}, "relaxation"),
    ],
)
def test_bad_arguments_raise_value_error_naming_the_field(kwargs, field):
    aug = augmented_model(random_model(2, q=2))
    with pytest.raises(ValueError, match=f"^{field}:"):
        synthesize(aug, **kwargs)


# ------------------------------------------------------------------------- lipschitz
def _random_decisions(aug, seed):
    """A random P > 0 (eigenvalues >= n1) and random L_j, to evaluate LMI blocks at."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(aug.n1, aug.n1))
    return a @ a.T + aug.n1 * np.eye(aug.n1), rng.normal(size=(aug.q, aug.n1, aug.p))


def test_lipschitz_blocks_match_the_s_procedure_condition(robot_aug):
    """Schur complement of the block w.r.t. -P equals the S-procedure matrix.

    [[psi'P psi - b^2 P + tau ell^2 I, psi'P], [P psi, P - tau I]] (docs/method.md section 7).
    """
    _model, aug = robot_aug
    n1 = aug.n1
    P, L = _random_decisions(aug, seed=3)
    tau, ell, beta = 0.7, 0.2, 0.9
    blocks, index = lmi_blocks("lipschitz", aug, beta, {"P": P, "L": L, "tau": np.array([[tau]])},
                               lipschitz_constant=ell)
    W = np.linalg.solve(P, L)
    for block, (_, j, h) in zip(blocks, index, strict=True):
        psi = aug.Qt[j] - W[j] @ aug.Tt[h]
        top = block[: 2 * n1, : 2 * n1]
        off = block[2 * n1 :, : 2 * n1]
        schur = top + off.T @ np.linalg.solve(P, off)  # removes the -P corner
        expected = np.block([
            [psi.T @ P @ psi - beta**2 * P + tau * ell**2 * np.eye(n1), psi.T @ P],
            [P @ psi, P - tau * np.eye(n1)],
        ])
        np.testing.assert_allclose(schur, expected, rtol=1e-9, atol=1e-9 * np.abs(P).max())


def test_lipschitz_feasible_for_small_ell_infeasible_for_large(robot_aug):
    _model, aug = robot_aug
    small = synthesize(aug, "lipschitz", 0.9, lipschitz_constant=1e-4)
    assert small.feasible, small.reason
    assert small.achieved_decay < 0.9 and small.lipschitz_constant == 1e-4
    big = synthesize(aug, "lipschitz", 0.9, lipschitz_constant=0.5)
    assert not big.feasible and big.reason


def test_lipschitz_needs_a_constant_and_common_outputs(robot_aug):
    _model, aug = robot_aug
    with pytest.raises(ValueError, match="lipschitz_constant"):
        synthesize(aug, "lipschitz", 0.9)
    model = random_model(2)  # rule-dependent C: Tt differs between rules
    with pytest.raises(ValueError, match="common to all rules"):
        synthesize(augmented_model(model), "lipschitz", 0.9, lipschitz_constant=0.1)


# ----------------------------------------------------------------------------- noise
def test_noise_blocks_are_the_bounded_real_lemma(robot_aug):
    """Schur complement of the block w.r.t. its -P and -I corners equals
    [[psi'P psi - b^2 P + Cz'Cz, psi'P W], [W'P psi, W'P W - kappa^2 I]]."""
    _model, aug = robot_aug
    n1, p = aug.n1, aug.p
    P, L = _random_decisions(aug, seed=5)
    k2, beta = 2.5, 0.9
    blocks, index = lmi_blocks("noise", aug, beta, {"P": P, "L": L, "kappa2": np.array([[k2]])})
    W = np.linalg.solve(P, L)
    Cz = np.eye(n1)[aug.r :]  # the fault part of the error
    nz = Cz.shape[0]
    for block, (_, j, h) in zip(blocks, index, strict=True):
        psi = aug.Qt[j] - W[j] @ aug.Tt[h]
        m = n1 + p
        corner = np.block([[-P, np.zeros((n1, nz))], [np.zeros((nz, n1)), -np.eye(nz)]])
        off = block[m:, :m]
        schur = block[:m, :m] - off.T @ np.linalg.solve(corner, off)
        expected = np.block([
            [psi.T @ P @ psi - beta**2 * P + Cz.T @ Cz, psi.T @ P @ W[j]],
            [W[j].T @ P @ psi, W[j].T @ P @ W[j] - k2 * np.eye(p)],
        ])
        np.testing.assert_allclose(schur, expected, rtol=1e-9, atol=1e-9 * np.abs(P).max())


def test_noise_design_trades_speed_for_less_noise_on_the_robot(robot_aug):
    """The certified gain falls as beta rises, and simulation on the robot's own model with
    sensor noise only confirms the noise design's fault error is below decay's and below
    its certificate (l2 gain kappa: sum |Cz e|^2 <= kappa^2 sum |v|^2 + V(0) = kappa^2 ...)."""
    _model, aug = robot_aug
    fast = synthesize(aug, "noise", 0.95)
    slow = synthesize(aug, "noise", 0.98)
    assert fast.feasible and slow.feasible, (fast.reason, slow.reason)
    assert slow.kappa < fast.kappa
    decay = synthesize(aug, "decay", 0.98)
    rng = np.random.default_rng(0)
    n = 3000
    v = rng.normal(size=(n, aug.p)) * 1e-3
    energies = {}
    for name, res in (("noise", slow), ("decay", decay)):
        W = res.gains
        e = np.zeros(aug.n1)
        energy = 0.0
        for k in range(n):  # error dynamics with a fixed rule pair (the LMI covers each)
            e = (aug.Qt[1] - W[1] @ aug.Tt[1]) @ e + W[1] @ v[k]
            energy += float(np.sum(e[aug.r :] ** 2))
        energies[name] = energy
    assert energies["noise"] < energies["decay"]
    assert energies["noise"] <= slow.kappa**2 * float(np.sum(v**2))


def test_a_failed_one_shot_minimisation_is_bisected_and_said(robot_aug, monkeypatch):
    """Where the minimisation of kappa^2 returns no point (Clarabel does that for noise at
    beta 0.9 on the robot), the fallback bisects kappa^2 over feasibility solves. Forced
    here on a case where the minimisation works (noise at 0.98), so its minimum is the
    reference: the bisected kappa is certified, within 10 % of it (BISECTION_RATIO on
    kappa^2), and the findings say it was bisected."""
    reference = synthesize(robot_aug[1], "noise", 0.98)
    assert reference.feasible and not any("bisected" in f for f in reference.findings)
    solve, calls = synthesis_solve.run_solver, []

    def first_solve_gives_no_point(problem, solver, options=None):
        calls.append(problem)
        return False if len(calls) == 1 else solve(problem, solver, options)

    monkeypatch.setattr(synthesis_solve, "run_solver", first_solve_gives_no_point)
    bisected = synthesize(robot_aug[1], "noise", 0.98)
    assert bisected.feasible, bisected.reason
    assert any("bisected" in f for f in bisected.findings)
    # 1e-3: the solver's tolerance on a certified point at the minimum
    assert reference.kappa * (1 - 1e-3) <= bisected.kappa <= 1.1 * reference.kappa
