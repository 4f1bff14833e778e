"""The fuzzy observer (17): run vs. step, measured premise, missing samples, and the
error dynamics (27)-(28) that every LMI of the synthesis rests on."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from model_factory import blend, estimator_aug, estimator_gains, random_model, tanh_premise

from observer import (
    DimensionError,
    DivergenceError,
    FuzzyObserver,
    ParameterError,
    SignalError,
    augmented_model,
)
from observer.decomposition import pairwise_difference


@pytest.fixture(scope="module")
def aug():
    return estimator_aug()


@pytest.fixture(scope="module")
def gains(aug):
    return estimator_gains(aug)


def record(aug, N=80, seed=13, nan_fraction=0.0):
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(N, aug.m))
    y = rng.normal(size=(N, aug.p))
    if nan_fraction:
        y[rng.random(size=y.shape) < nan_fraction] = np.nan
    return u, y


# --------------------------------------------------------------------- run vs. step
def test_run_equals_repeated_step(aug, gains):
    obs = FuzzyObserver(aug, gains, tanh_premise)
    u, y = record(aug, nan_fraction=0.2)
    x0 = np.random.default_rng(14).normal(size=aug.n1)
    traj = obs.run(u, y, x1_initial=x0)
    x = x0.copy()
    for k in range(y.shape[0]):
        np.testing.assert_array_equal(traj.x1[k], x)  # the estimate used at sample k
        x_next, x2, y_hat, mu = obs.step(x, u[k], y[k])
        np.testing.assert_array_equal(traj.x2[k], x2)
        np.testing.assert_array_equal(traj.y[k], y_hat)
        np.testing.assert_array_equal(traj.weights[k], mu)
        np.testing.assert_array_equal(mu, tanh_premise(x, u[k]))
        x = x_next
    np.testing.assert_array_equal(traj.x1_next, x)
    assert traj.x1.shape == (y.shape[0], aug.n1)
    assert traj.x2.shape == (y.shape[0], aug.Mt.shape[1])


def test_run_starts_from_zero_and_does_not_modify_initial_state(aug, gains):
    obs = FuzzyObserver(aug, gains, tanh_premise)
    u, y = record(aug, N=5)
    np.testing.assert_array_equal(obs.run(u, y).x1[0], 0.0)
    x0 = np.ones(aug.n1)
    obs.run(u, y, x1_initial=x0)
    np.testing.assert_array_equal(x0, 1.0)


def test_step_is_eq_17(aug, gains):
    """One step written out from eq. (17)."""
    rng = np.random.default_rng(15)
    x, u, y = rng.normal(size=aug.n1), rng.normal(size=aug.m), rng.normal(size=aug.p)
    obs = FuzzyObserver(aug, gains, tanh_premise)
    x_next, x2, y_hat, mu = obs.step(x, u, y)
    want_y = blend(mu, aug.Tt) @ x + blend(mu, aug.U) @ u
    want_x2 = blend(mu, aug.Mt) @ x + blend(mu, aug.N) @ u
    want_next = blend(mu, aug.Qt) @ x + blend(mu, aug.Rt) @ u - blend(mu, gains) @ (want_y - y)
    # Same products, grouped differently (stacked [Qt Rt -W] @ [x; u; e]): rounding only.
    np.testing.assert_allclose(y_hat, want_y, rtol=0, atol=1e-12)
    np.testing.assert_allclose(x2, want_x2, rtol=0, atol=1e-12)
    np.testing.assert_allclose(x_next, want_next, rtol=0, atol=1e-12)


def test_measured_premise_weights_are_used(aug, gains):
    u, y = record(aug, N=60, nan_fraction=0.1)
    MU = np.random.default_rng(16).dirichlet(np.ones(aug.q), size=y.shape[0])

    def must_not_be_called(x1, u):
        raise AssertionError("premise called in measured-premise mode")

    measured = FuzzyObserver(aug, gains, must_not_be_called).run(u, y, weights=MU)
    rows = iter(MU)
    replay = FuzzyObserver(aug, gains, lambda x1, u: next(rows)).run(u, y)
    np.testing.assert_array_equal(measured.weights, MU)
    for name in ("x1", "x2", "y", "x1_next"):
        np.testing.assert_array_equal(getattr(measured, name), getattr(replay, name))
    # The weights matter: the estimate-based premise gives another trajectory.
    own = FuzzyObserver(aug, gains, tanh_premise).run(u, y)
    assert np.abs(own.x1 - measured.x1).max() > 1e-3


# ------------------------------------------------------------------ missing samples
def test_fully_missing_sample_is_pure_prediction(aug, gains):
    rng = np.random.default_rng(17)
    x, u = rng.normal(size=aug.n1), rng.normal(size=aug.m)
    obs = FuzzyObserver(aug, gains, tanh_premise)
    open_loop = FuzzyObserver(aug, np.zeros_like(gains), tanh_premise)
    got = obs.step(x, u, np.full(aug.p, np.nan))
    want = open_loop.step(x, u, rng.normal(size=aug.p))  # W = 0: y is irrelevant
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a, b)
    assert np.all(np.isfinite(got[2]))  # the output estimate is still computed


@pytest.mark.parametrize("channel", [0, 1, 2])
def test_partially_missing_sample_zeroes_only_that_innovation(aug, gains, channel):
    rng = np.random.default_rng(18 + channel)
    x, u, y = rng.normal(size=aug.n1), rng.normal(size=aug.m), rng.normal(size=aug.p)
    obs = FuzzyObserver(aug, gains, tanh_premise)
    y_nan = y.copy()
    y_nan[channel] = np.nan
    x_next, _, y_hat, mu = obs.step(x, u, y_nan)
    e = y_hat - y
    e[channel] = 0.0
    want = blend(mu, aug.Qt) @ x + blend(mu, aug.Rt) @ u - blend(mu, gains) @ e
    np.testing.assert_allclose(x_next, want, rtol=0, atol=1e-12)  # rounding only
    # Equivalently: as if that channel had been measured equal to its estimate.
    y_fill = y.copy()
    y_fill[channel] = y_hat[channel]
    np.testing.assert_allclose(x_next, obs.step(x, u, y_fill)[0], rtol=0, atol=1e-12)
    # And the other channels still correct the estimate.
    assert np.abs(x_next - obs.step(x, u, np.full(aug.p, np.nan))[0]).max() > 1e-6


def test_nan_never_enters_the_state(aug, gains):
    u, y = record(aug, N=300, seed=19, nan_fraction=0.4)
    y[10:20] = np.nan  # a run of fully missing samples
    traj = FuzzyObserver(aug, 0.05 * gains, tanh_premise).run(u, y)
    for name in ("x1", "x2", "y", "weights", "x1_next"):
        assert np.all(np.isfinite(getattr(traj, name))), name


# ------------------------------------------------------------------ invalid inputs
@pytest.mark.parametrize(
    "weights",
    [np.array([0.6, 0.6]), np.array([1.2, -0.2]), np.array([0.5, 0.4]),
     np.array([np.inf, 1.0]), np.array([np.nan, 1.0])],
)
def test_non_convex_weights_raise_value_error(aug, gains, weights):
    obs = FuzzyObserver(aug, gains, tanh_premise)
    with pytest.raises(ValueError, match="convex"):
        obs.step(np.zeros(aug.n1), np.zeros(aug.m), np.zeros(aug.p), weights=weights)
    with pytest.raises(ValueError, match="convex"):
        FuzzyObserver(aug, gains, lambda x1, u: weights).step(
            np.zeros(aug.n1), np.zeros(aug.m), np.zeros(aug.p)
        )


def test_weights_of_wrong_length_raise_dimension_error(aug, gains):
    obs = FuzzyObserver(aug, gains, tanh_premise)
    with pytest.raises(DimensionError, match="weights"):
        obs.step(np.zeros(aug.n1), np.zeros(aug.m), np.zeros(aug.p), weights=[1.0, 0.0, 0.0])


@pytest.mark.parametrize(
    "shape_change", [(1, 0, 0), (0, 1, 0), (0, 0, -1)], ids=["q", "n1", "p"]
)
def test_wrong_gain_shape_raises_dimension_error(aug, shape_change):
    shape = tuple(s + d for s, d in zip((aug.q, aug.n1, aug.p), shape_change, strict=True))
    with pytest.raises(DimensionError, match="gains"):
        FuzzyObserver(aug, np.zeros(shape), tanh_premise)
    with pytest.raises(DimensionError, match="gains"):
        FuzzyObserver(aug, np.zeros((aug.n1, aug.p)), tanh_premise)


def test_wrong_record_shapes_raise_dimension_error(aug, gains):
    obs = FuzzyObserver(aug, gains, tanh_premise)
    u, y = record(aug, N=10)
    with pytest.raises(DimensionError, match="u, y"):
        obs.run(u[:9], y)
    with pytest.raises(DimensionError, match="u, y"):
        obs.run(u, y[:, :2])
    with pytest.raises(DimensionError, match="x1_initial"):
        obs.run(u, y, x1_initial=np.zeros(aug.n1 + 1))


# ------------------------------------------------------------- error dynamics (27)
def test_error_dynamics_identity_27_28():
    """gamma1 = X1h - X1 (eq. 18) obeys eq. (27) with psi, Theta, Xi of eq. (28).

    Truth: the augmented model (15) with weights from the TRUE state; observer (17) with
    weights from its estimate (unmeasured premise, tanh of the first state).  The model
    (stable_scale 0.6) and the small gains keep every signal O(1) over the run, so that an
    absolute 1e-10 is a real test (the identity is exact; rounding is ~1e-14 here).
    """
    aug = augmented_model(random_model(11, q=2, r=3, n_alg=2, m=2, p=3, n_a=1, n_s=1,
                                       feedthrough=True, stable_scale=0.6))
    W = 0.05 * np.random.default_rng(12).normal(size=(aug.q, aug.n1, aug.p))
    rng = np.random.default_rng(20)
    obs = FuzzyObserver(aug, W, tanh_premise)
    Qt, Rt, Tt, U = aug.Qt, aug.Rt, aug.Tt, aug.U
    dQt, dRt = pairwise_difference(Qt), pairwise_difference(Rt)
    dTt, dU = pairwise_difference(Tt), pairwise_difference(U)
    q = aug.q
    x = np.concatenate([rng.normal(size=aug.r), [0.7, -0.4]])  # nonzero constant faults
    xh = np.zeros(aug.n1)
    mismatch, size = 0.0, 0.0
    for k in range(60):
        u = 0.5 * rng.normal(size=aug.m)
        mu = tanh_premise(x, u)
        y = blend(mu, Tt) @ x + blend(mu, U) @ u
        x_next = blend(mu, Qt) @ x + blend(mu, Rt) @ u
        xh_next, _, _, muh = obs.step(xh, u, y)
        mismatch = max(mismatch, np.abs(mu - muh).max())
        size = max(size, np.abs(x).max(), np.abs(xh).max())
        gamma = xh - x
        rhs = np.zeros(aug.n1)
        for i in range(q):
            for j in range(q):
                for h in range(q):
                    psi = Qt[j] - W[j] @ Tt[h]
                    theta = W[j] @ dTt[i, h] - dQt[i, j]
                    xi = W[j] @ dU[i, h] - dRt[i, j]
                    rhs += mu[i] * muh[j] * muh[h] * (psi @ gamma + theta @ x + xi @ u)
        np.testing.assert_allclose(xh_next - x_next, rhs, rtol=0, atol=1e-10,
                                   err_msg=f"step {k}")
        x, xh = x_next, xh_next
    assert size < 100.0  # the absolute tolerance above is meaningful
    # The premise really was mismatched (otherwise Theta and Xi were never exercised).
    assert mismatch > 0.05


# ----------------------------------------------------- bad arguments (issue 10)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_gains_are_refused(aug, gains, bad):
    W = gains.copy()
    W[1, 2, 0] = bad
    with pytest.raises(ParameterError, match=r"^gains:"):
        FuzzyObserver(aug, W, tanh_premise)


def test_wrong_kinds_of_argument_are_type_errors(aug, gains):
    with pytest.raises(TypeError, match=r"^aug:"):
        FuzzyObserver({"Qt": aug.Qt}, gains, tanh_premise)
    with pytest.raises(TypeError, match=r"^premise:"):
        FuzzyObserver(aug, gains, "tanh")
    with pytest.raises(TypeError, match=r"^gains:"):
        FuzzyObserver(aug, gains.astype(complex), tanh_premise)


@pytest.mark.parametrize(
    ("name", "index", "value"),
    [("u", (3, 0), np.nan), ("u", (0, 1), np.inf), ("y", (5, 2), np.inf),
     ("y", (0, 0), -np.inf), ("x1_initial", (1,), np.nan), ("x1_initial", (0,), np.inf)],
)
def test_non_finite_records_are_refused_naming_them(aug, gains, name, index, value):
    obs = FuzzyObserver(aug, gains, tanh_premise)
    u, y = record(aug, N=10)
    args = {"u": u, "y": y, "x1_initial": np.zeros(aug.n1)}
    args[name] = args[name].copy()
    args[name][index] = value
    with pytest.raises(SignalError, match=f"^{name}:"):
        obs.run(**args)
    if name != "x1_initial":
        k = index[0]
        with pytest.raises(SignalError, match=f"^{name}:"):
            obs.step(np.zeros(aug.n1), args["u"][k], args["y"][k])


def test_nan_in_y_is_not_sampled_but_not_an_error(aug, gains):
    obs = FuzzyObserver(aug, gains, tanh_premise)
    u, y = record(aug, N=10)
    y[:, 1] = np.nan
    traj = obs.run(u, y)
    assert np.isfinite(traj.x1).all() and np.isfinite(traj.x1_next).all()


@pytest.mark.parametrize("rows", [9, 11])
def test_measured_weights_of_the_wrong_length_are_refused(aug, gains, rows):
    obs = FuzzyObserver(aug, gains, tanh_premise)
    u, y = record(aug, N=10)
    with pytest.raises(DimensionError, match=r"^weights:"):
        obs.run(u, y, weights=np.tile([0.5, 0.5], (rows, 1)))


def test_non_convex_measured_weights_are_refused_before_the_loop(aug, gains):
    calls = []
    obs = FuzzyObserver(aug, gains, lambda x1, u: calls.append(1) or tanh_premise(x1, u))
    u, y = record(aug, N=10)
    weights = np.tile([0.5, 0.5], (10, 1))
    weights[7] = [np.nan, 1.0]
    with pytest.raises(SignalError, match=r"convex.*sample 7"):
        obs.run(u, y, weights=weights)
    assert not calls  # measured-premise mode never calls the premise


def test_premise_of_the_wrong_shape_is_a_dimension_error(aug, gains):
    obs = FuzzyObserver(aug, gains, lambda x1, u: np.array([1.0]))
    u, y = record(aug, N=5)
    with pytest.raises(DimensionError, match="premise returned shape"):
        obs.run(u, y)


def test_overflowing_estimate_raises_divergence_error_at_the_first_bad_sample(aug):
    """Gains of 1e100 blow the estimate up by ~1e100 per step; the error names the first
    sample whose estimate is not finite, which repeated step() calls find independently."""
    W = np.full((aug.q, aug.n1, aug.p), 1e100)
    obs = FuzzyObserver(aug, W, lambda x1, u: np.array([0.5, 0.5]))
    u, y = record(aug, N=20)
    x, first_bad = np.zeros(aug.n1), None
    for k in range(20):
        try:
            x = obs.step(x, u[k], y[k])[0]
        except DivergenceError:
            first_bad = k + 1  # step k's result is the estimate of sample k + 1
            break
    assert first_bad is not None and first_bad < 20
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning: overflow on the way
        with pytest.raises(DivergenceError, match=f"at sample {first_bad} "):
            obs.run(u, y)
