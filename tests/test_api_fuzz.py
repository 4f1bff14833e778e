"""Property tests over the public API of ``observer``: for any argument, a call either
returns a clean result (every number finite) or raises one of the package's typed errors
(:class:`observer.ObserverError`, each also a built-in ``ValueError``, ``TypeError``,
``RuntimeError`` or ``FloatingPointError``), and never emits a warning.

The arguments are a valid reference call with one or more arguments replaced by a
mutation: NaN, inf, huge or complex entries, strings, mappings, ragged nests, wrong
shapes, booleans, ``None``.  Where a mutation makes the call certainly invalid (the
``*_refused`` tests), an error is required; elsewhere either outcome is accepted but the
result must be finite.  About 1300 examples in all; synthesis is fuzzed mostly on the
argument checks that fail before cvxpy is reached, on a 2-state model.
"""

from __future__ import annotations

import dataclasses
import math
import tempfile
import warnings
from decimal import Decimal
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, currently_in_test_context, event, given, settings
from hypothesis import strategies as st
from model_factory import estimator_aug, estimator_gains, tanh_premise

from observer import (
    AssumptionReport,
    AugmentedModel,
    DescriptorTSModel,
    FuzzyObserver,
    ObserverError,
    RuleCheck,
    augmented_model,
    check_assumptions,
    load_model,
    synthesize,
)
from observer.filters import ExtendedKalmanFilter, SteadyStateKalmanFilter

FUZZ = settings(deadline=None, suppress_health_check=[HealthCheck.too_slow],
                derandomize=True)


def fuzz(max_examples: int) -> settings:
    """The shared settings with ``max_examples`` (deterministic: same examples each run)."""
    return settings(FUZZ, max_examples=max_examples)
BUILTIN_BASES = (ValueError, TypeError, RuntimeError, ArithmeticError)

# ------------------------------------------------------------------------- helpers
NAN, INF = float("nan"), float("inf")
#: Values that no numeric argument should take silently (as an entry or as a whole).
NASTY = [NAN, INF, -INF, 1e308, -1e308, 10**400, 1j, 1 + 2j, True, None, "1.0", "abc",
         b"x", {}, {"a": 1}, [], Fraction(1, 3), Decimal("1.5"), object()]


def outcome(fn, *args, **kwargs):
    """``("ok", result)`` or ``("error", exc)`` for a typed error; anything else, and any
    warning, fails the test."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            result = fn(*args, **kwargs)
        except ObserverError as exc:
            assert isinstance(exc, BUILTIN_BASES), type(exc)
            assert str(exc) and "\n" not in str(exc), repr(exc)
            status = ("error", exc)
        else:
            status = ("ok", result)
    assert not caught, [f"{w.category.__name__}: {w.message}" for w in caught]
    if currently_in_test_context():  # --hypothesis-show-statistics lists the outcomes
        event(f"{getattr(fn, '__qualname__', fn)}: " + (
            "ok" if status[0] == "ok" else type(status[1]).__name__))
    return status


def assert_clean(value, path="result"):
    """Every float reachable from ``value`` (arrays, tuples, dataclasses) is finite."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "fc":
            assert np.isfinite(value).all(), f"{path} holds NaN or inf"
        return
    if isinstance(value, float):
        assert math.isfinite(value), f"{path} = {value}"
    elif isinstance(value, tuple | list):
        for i, v in enumerate(value):
            assert_clean(v, f"{path}[{i}]")
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            assert_clean(getattr(value, f.name), f"{path}.{f.name}")


def returns_clean_or_typed(fn, *args, **kwargs):
    kind, value = outcome(fn, *args, **kwargs)
    if kind == "ok":
        assert_clean(value)
    return kind, value


def refused(fn, *args, **kwargs):
    kind, value = outcome(fn, *args, **kwargs)
    assert kind == "error", f"accepted a bad argument, returned {value!r:.200}"
    return value


@st.composite
def mutation(draw, base, *, certain: bool = False):
    """``base`` (array_like) or a mutation of it; ``certain``: always an invalid one
    (a non-finite, non-real or non-numeric value, never only a changed shape)."""
    arr = np.array(base, dtype=float)
    kinds = ["entry", "whole", "complex", "ragged", "strings"]
    if not certain:
        kinds += ["shape", "scale", "list"]
        if draw(st.integers(0, 9)) < 7:  # most arguments of a call stay valid
            kinds = ["keep", "list"]
    kind = draw(st.sampled_from(kinds))
    if kind == "keep":
        return arr
    if kind == "list":
        return arr.tolist()
    if kind == "scale":
        return arr * draw(st.sampled_from([1e300, -1e300, 1e-300, 0.0]))
    if kind == "shape":
        shape = draw(st.lists(st.integers(0, 4), min_size=0, max_size=4))
        return np.zeros(shape)
    if kind == "complex":
        return arr.astype(complex) + 1j * draw(st.sampled_from([0.0, 1.0, 1e-12]))
    if kind == "strings":
        return arr.astype(str)
    if kind == "ragged":
        nested = arr.tolist() if arr.ndim >= 2 and arr.shape[-1] else [[1.0, 2.0], []]
        flat = nested
        while isinstance(flat[0], list) and flat[0] and isinstance(flat[0][0], list):
            flat = flat[0]
        flat[0] = [*flat[0], 1.0] if isinstance(flat[0], list) else [flat[0], 1.0]
        return nested
    if kind == "whole":
        bad = [v for v in NASTY if not (isinstance(v, int | float | Fraction | Decimal)
                                        and math.isfinite(float(abs(v)) if not isinstance(
                                            v, int) or abs(v) < 1e300 else INF))]
        return draw(st.sampled_from(bad if certain else NASTY))
    # one entry replaced (an object array, or a list when the shape allows)
    if arr.size == 0:
        return draw(st.sampled_from([NAN, "x", {}]))
    obj = arr.astype(object)
    index = tuple(draw(st.integers(0, s - 1)) for s in arr.shape)
    pool = [NAN, INF, -INF, 1j, "x", None, 10**400] if certain else NASTY
    obj[index] = draw(st.sampled_from(pool))
    return obj.tolist() if draw(st.booleans()) else obj


# ---------------------------------------------------------------- reference objects
E3 = np.diag([1.0, 1.0, 0.0])
A3 = np.array([[[0.5, 0.1, 0.2], [0.0, 0.4, 0.1], [0.3, 0.1, -1.0]],
               [[0.4, 0.0, 0.2], [0.1, 0.5, 0.1], [0.3, 0.2, -1.2]]])
B3 = np.array([[0.0], [1.0], [0.5]])
C3 = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.3]])
FA3 = np.array([[0.0], [1.0], [0.0]])
FS3 = np.array([[0.0], [1.0]])
MODEL_ARGS = {"E": E3, "A": A3, "B": B3, "C": C3, "Fa": FA3, "Fs": FS3}
MODEL = DescriptorTSModel.from_matrices(**MODEL_ARGS)

#: The augmented model and gains of test_estimator.py.
AUG = estimator_aug()
GAINS = estimator_gains(AUG)
N_SAMPLES = 12
U = np.random.default_rng(13).normal(size=(N_SAMPLES, AUG.m))
Y = np.random.default_rng(14).normal(size=(N_SAMPLES, AUG.p))
WEIGHTS = np.tile([0.3, 0.7], (N_SAMPLES, 1))

#: A 2-state model (r = 1) with a sensor fault: synthesis on it takes ~20 ms.
TINY = augmented_model(DescriptorTSModel.from_matrices(
    np.diag([1.0, 0.0]), [[0.5, 0.1], [0.2, -1.0]], [[1.0], [0.0]], [[1.0, 0.3]],
    Fs=[[1.0]]))


# ------------------------------------------------------------- DescriptorTSModel
@fuzz(250)
@given(st.data())
def test_from_matrices_returns_a_finite_model_or_a_typed_error(data):
    kwargs = {k: data.draw(mutation(v), label=k) for k, v in MODEL_ARGS.items()}
    kwargs["state_names"] = data.draw(st.sampled_from(
        [None, ["a", "b", "c"], ["a"], "abc", [1, 2, 3], 5, {"a": 1}]), label="state_names")
    kwargs["sample_time"] = data.draw(st.sampled_from(
        [None, 0.01, 1, 0.0, -1.0, NAN, INF, "0.01", True, [0.01], 1j]), label="sample_time")
    kind, model = returns_clean_or_typed(DescriptorTSModel.from_matrices, **kwargs)
    if kind == "ok":
        assert model.A.shape == (model.q, model.n, model.n)
        returns_clean_or_typed(augmented_model, model)
        returns_clean_or_typed(check_assumptions, model)


@fuzz(100)
@given(st.data())
def test_from_matrices_refuses_non_finite_or_non_real_matrices(data):
    key = data.draw(st.sampled_from(sorted(MODEL_ARGS)), label="key")
    kwargs = {**MODEL_ARGS, key: data.draw(mutation(MODEL_ARGS[key], certain=True))}
    refused(DescriptorTSModel.from_matrices, **kwargs)


@fuzz(100)
@given(st.data())
def test_model_step_and_output(data):
    mu = data.draw(mutation([0.4, 0.6]), label="weights")
    z = data.draw(mutation(np.ones(MODEL.n)), label="z")
    u = data.draw(mutation([0.5]), label="u")
    fa = data.draw(st.one_of(st.none(), mutation([0.1])), label="fa")
    fs = data.draw(st.one_of(st.none(), mutation([0.2])), label="fs")
    returns_clean_or_typed(MODEL.step, mu, z, u, fa)
    returns_clean_or_typed(MODEL.output, mu, z, u, fa, fs)


@fuzz(60)
@given(st.data())
def test_augmented_model_built_by_hand(data):
    fields = {name: data.draw(mutation(getattr(TINY, name)), label=name)
              for name in ("Qt", "Rt", "Mt", "N", "Tt", "U")}
    fields["r"] = data.draw(st.sampled_from([1, 0, -1, 1.5, "1", True, None]), label="r")
    fields["n_f"] = data.draw(st.sampled_from([1, 2, -1, None]), label="n_f")
    returns_clean_or_typed(AugmentedModel, **fields)


@fuzz(60)
@given(st.data())
def test_descriptor_model_built_by_hand(data):
    fields = {name: data.draw(mutation(getattr(MODEL, name)), label=name)
              for name in ("E", "A", "B", "C", "D", "Fa", "Da", "Fs")}
    fields["state_names"] = data.draw(st.sampled_from([(), ("a", "b", "c"), ("a",), "abc"]))
    fields["sample_time"] = data.draw(st.sampled_from([None, 0.01, NAN, -1.0, "x"]))
    kind, model = returns_clean_or_typed(DescriptorTSModel, **fields)
    if kind == "ok":
        returns_clean_or_typed(augmented_model, model)


@fuzz(10)
@given(st.sampled_from([None, "model", {"A": A3}, [E3, A3], 3.0, TINY]))
def test_model_functions_refuse_what_is_not_a_model(value):
    refused(augmented_model, value)
    refused(check_assumptions, value)


@fuzz(40)
@given(rule=st.sampled_from([1, np.int64(2), "1", 1.5, None, True]),
       ok=st.sampled_from([True, np.bool_(False), 1, "yes", None]),
       checks=st.sampled_from([(), [], 5, "ab", [None]]))
def test_assumption_report_records(rule, ok, checks):
    kind, check = returns_clean_or_typed(RuleCheck, rule, "condition", ok, "detail")
    if kind == "ok":
        assert type(check.rule) is int and type(check.ok) is bool
        returns_clean_or_typed(AssumptionReport, (check,))
    returns_clean_or_typed(AssumptionReport, checks)


# ------------------------------------------------------------------ FuzzyObserver
def _premise_returning(value):
    return lambda x1, u: value


@fuzz(250)
@given(st.data())
def test_fuzzy_observer_run_and_step(data):
    gains = data.draw(mutation(GAINS), label="gains")
    premise = data.draw(st.sampled_from(
        [tanh_premise, _premise_returning([0.5, 0.5]), _premise_returning([NAN, 1.0]),
         _premise_returning([0.5]), _premise_returning(0.5), _premise_returning("ab"),
         _premise_returning([0.5 + 1j, 0.5]), None, "tanh"]), label="premise")
    kind, obs = outcome(FuzzyObserver, AUG, gains, premise)
    if kind == "error":
        return
    u = data.draw(mutation(U), label="u")
    y = data.draw(mutation(Y), label="y")
    x0 = data.draw(st.one_of(st.none(), mutation(np.zeros(AUG.n1))), label="x1_initial")
    weights = data.draw(st.one_of(st.none(), mutation(WEIGHTS)), label="weights")
    returns_clean_or_typed(obs.run, u, y, x0, weights)
    returns_clean_or_typed(obs.step, np.zeros(AUG.n1) if x0 is None else x0,
                           data.draw(mutation(U[0]), label="u_k"),
                           data.draw(mutation(Y[0]), label="y_k"),
                           data.draw(st.one_of(st.none(), mutation(WEIGHTS[0])), label="mu"))


@fuzz(100)
@given(st.data())
def test_fuzzy_observer_refuses_bad_records(data):
    obs = FuzzyObserver(AUG, GAINS, tanh_premise)
    which = data.draw(st.sampled_from(["u", "y", "x1_initial", "weights", "gains"]))
    args = {"u": U, "y": Y, "x1_initial": np.zeros(AUG.n1), "weights": WEIGHTS}
    if which == "gains":
        refused(FuzzyObserver, AUG, data.draw(mutation(GAINS, certain=True)), tanh_premise)
        return
    bad = data.draw(mutation(args[which], certain=True), label=which)
    assume(not (which == "y" and _only_nan(bad)))  # NaN in y: "not sampled", valid
    assume(not (bad is None and which in ("x1_initial", "weights")))  # None: the default
    refused(obs.run, **{**args, which: bad})


def _only_nan(value) -> bool:
    """Whether ``value`` is a float array whose only non-finite entries are NaN."""
    try:
        arr = np.asarray(value)
        if arr.dtype.kind == "O" and all(type(v) is float for v in arr.flat):
            arr = arr.astype(float)
    except (TypeError, ValueError, OverflowError):
        return False
    return arr.dtype.kind == "f" and not np.isinf(arr).any()


def test_inf_in_y_is_refused_but_nan_is_not_sampled():
    obs = FuzzyObserver(AUG, GAINS, tanh_premise)
    y = Y.copy()
    y[3, 1] = np.nan
    assert_clean(obs.run(U, y))
    y[4, 0] = np.inf
    assert "y" in str(refused(obs.run, U, y))


# ---------------------------------------------------------------------- filters
FA = np.array([[1.0, 0.05], [-0.02, 0.99]])
FB = np.array([[0.0], [0.05]])
FC = np.array([[1.0, 0.0]])
FD = np.zeros((1, 1))
FQ = np.diag([1e-4, 1e-3])
FR = np.array([[1e-2]])
FU = np.sin(np.arange(10.0))[:, None]
FY = np.cos(np.arange(10.0))[:, None]


@fuzz(120)
@given(st.data())
def test_steady_state_kalman_filter(data):
    args = [data.draw(mutation(v), label=name) for name, v in
            (("A", FA), ("B", FB), ("C", FC), ("D", FD), ("Q", FQ), ("R", FR))]
    kind, kf = returns_clean_or_typed(SteadyStateKalmanFilter, *args)
    if kind == "ok":
        returns_clean_or_typed(kf.run, data.draw(mutation(FU)), data.draw(mutation(FY)),
                               data.draw(mutation(np.zeros(kf.n))))


def _linear(matrix, offset):
    return lambda x, u: (matrix @ x + offset @ u, matrix)


@fuzz(120)
@given(st.data())
def test_extended_kalman_filter(data):
    transition = data.draw(st.sampled_from(
        [_linear(FA, FB), lambda x, u: (x[:1], FA), lambda x, u: x, None]), label="f")
    output = data.draw(st.sampled_from([_linear(FC, FD), lambda x, u: (x, FC), FC, FC[:, :1],
                                        "FC"]), label="h")  # a matrix: the one-pass path
    Q = data.draw(mutation(FQ), label="Q")
    R = data.draw(mutation(FR), label="R")
    n_inputs = data.draw(st.sampled_from([1, 0, -1, 1.0, "1", True]), label="n_inputs")
    kind, ekf = outcome(ExtendedKalmanFilter, transition, output, Q, R, n_inputs)
    if kind == "ok":
        returns_clean_or_typed(ekf.run, data.draw(mutation(FU)), data.draw(mutation(FY)),
                               data.draw(mutation(np.zeros(2))),
                               data.draw(mutation(np.eye(2))))
        returns_clean_or_typed(ekf.predict, data.draw(mutation(np.zeros(2))), np.eye(2),
                               data.draw(mutation([0.0])))


# -------------------------------------------------------------------- synthesis
VALID = {
    "method": ["decay", "l2", "noise", "lipschitz", "meanvalue"],
    "beta": [0.9, 0.5, np.float64(0.95)],
    "margin": [1e-4, 1e-3],
    "relaxation": ["none", "tanaka-wang"],
    "solver": ["CLARABEL", "clarabel"],
}
INVALID = {
    "method": ["lyapunov", "", None, 3, ["decay"]],
    "beta": [0.0, 1.0, 1.5, -0.1, NAN, INF, "0.9", None, True, 1j, [0.9], 10**400],
    "margin": [0.0, -1e-4, NAN, INF, -INF, "1e-4", None, 1j, [1e-4]],
    "relaxation": ["sos", "", None, 1],
    "solver": ["NO_SUCH_SOLVER", "OSQP", "HIGHS", "", None, 1],
    "lipschitz_constant": [0.0, -0.1, NAN, INF, "0.1", 1j],
    "vertices": [np.full((1, 2, 2), np.nan), np.ones((1, 2, 2)) * 1j, "Qt", {"Qt": 1}],
}


def _tiny_with_nan() -> AugmentedModel:
    aug = augmented_model(DescriptorTSModel.from_matrices(
        np.diag([1.0, 0.0]), [[0.5, 0.1], [0.2, -1.0]], [[1.0], [0.0]], [[1.0, 0.3]],
        Fs=[[1.0]]))
    aug.Qt[0, 0, 0] = np.nan  # changed after the checks of construction
    return aug


@fuzz(200)
@given(st.data())
def test_synthesize_refuses_bad_arguments_before_solving(data):
    bad = data.draw(st.sets(st.sampled_from([*INVALID, "aug"]), min_size=1, max_size=3),
                    label="invalid")
    kwargs = {key: data.draw(st.sampled_from(INVALID[key] if key in bad else choices),
                             label=key) for key, choices in VALID.items()}
    # the data the method needs, valid unless drawn invalid
    if kwargs["method"] == "lipschitz":
        kwargs["lipschitz_constant"] = 0.01
    if kwargs["method"] == "meanvalue":
        kwargs["vertices"] = TINY.Qt
    for key in ("lipschitz_constant", "vertices"):
        if key in bad:
            kwargs[key] = data.draw(st.sampled_from(INVALID[key]), label=key)
    aug = TINY
    if "aug" in bad:
        aug = data.draw(st.sampled_from([None, "aug", {"Qt": 1}, MODEL, _tiny_with_nan()]))
    error = refused(synthesize, aug, **kwargs)
    first_word = str(error).split(":")[0]
    assert first_word.startswith((*bad, "aug", "method")), str(error)


@fuzz(25)
@given(method=st.sampled_from(VALID["method"] + ["paper"]),
       beta=st.floats(0.05, 0.99), margin=st.sampled_from([1e-5, 1e-4, 1e-2, 10.0]),
       relaxation=st.sampled_from(VALID["relaxation"]))
def test_synthesize_valid_arguments_give_a_clean_result(method, beta, margin, relaxation):
    extra = {"lipschitz_constant": 0.01} if method == "lipschitz" else {}
    if method == "meanvalue":
        extra = {"vertices": TINY.Qt}
    kind, result = outcome(synthesize, TINY, method, beta, margin=margin,
                           relaxation=relaxation, **extra)
    assert kind == "ok", result
    assert isinstance(result.feasible, bool)
    if result.feasible:
        assert_clean(result.gains)
        assert result.achieved_decay < 1.0
    else:
        assert result.reason


# ------------------------------------------------------------------- model files
@fuzz(100)
@given(st.data())
def test_load_model_from_a_fuzzed_npz(data):
    arrays = {k: data.draw(mutation(v), label=k) for k, v in MODEL_ARGS.items()}
    arrays["sample_time"] = data.draw(st.sampled_from(
        [0.01, 0.0, -1.0, NAN, INF, "0.01", True, [0.01], 1j]), label="sample_time")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "model.npz"
        try:
            np.savez(path, **{k: np.asarray(v) for k, v in arrays.items()})
        except (ValueError, TypeError):
            # a ragged nest cannot even be written: nothing to load
            return
        returns_clean_or_typed(load_model, path)


@pytest.mark.parametrize("path", [None, 3, ["m.toml"], "", "\0bad.toml", "/no/such.npz"])
def test_load_model_refuses_what_is_not_a_model_path(path):
    refused(load_model, path)


# ------------------------------------------------------------ one case per class
def test_unknown_solver_is_refused_not_replaced_by_scs():
    for name in ("NO_SUCH_SOLVER", "OSQP", "MOSEK_TYPO"):  # OSQP: installed, but no SDP
        error = refused(synthesize, TINY, "decay", 0.9, solver=name)
        assert str(error).startswith("solver:") and "CLARABEL" in str(error)
    result = synthesize(TINY, "decay", 0.9, solver="scs")  # names are case-insensitive
    assert result.solver == "SCS"


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [({"beta": "0.9"}, "beta"), ({"beta": True}, "beta"), ({"beta": 10**400}, "beta"),
     ({"margin": INF}, "margin"), ({"margin": "1e-4"}, "margin"),
     ({"method": None}, "method"), ({"relaxation": 2}, "relaxation"),
     ({"solver": None}, "solver"), ({"lipschitz_constant": NAN}, "lipschitz_constant")],
)
def test_synthesize_names_the_bad_argument(kwargs, field):
    assert str(refused(synthesize, TINY, **kwargs)).startswith(f"{field}:")


def test_synthesize_refuses_nan_model_data_before_cvxpy():
    assert str(refused(synthesize, _tiny_with_nan())).startswith("aug.Qt:")


@pytest.mark.parametrize(
    ("name", "value"),
    [("process_cov", np.diag([1e-4, -1e-3])), ("process_cov", [[1e-4, 1.0], [0.0, 1e-3]]),
     ("measurement_cov", [[0.0]]), ("measurement_cov", [[NAN]]), ("A", FA * 1j)],
)
def test_filters_refuse_bad_matrices(name, value):
    args = {"A": FA, "B": FB, "C": FC, "D": FD, "process_cov": FQ, "measurement_cov": FR}
    error = refused(SteadyStateKalmanFilter, **{**args, name: value})
    assert str(error).startswith(name)
    if name != "A":
        ekf_args = {"process_cov": FQ, "measurement_cov": FR, name: value}
        refused(ExtendedKalmanFilter, _linear(FA, FB), _linear(FC, FD), **ekf_args)


def test_filters_refuse_bad_records_and_accept_nan_outputs():
    kf = SteadyStateKalmanFilter(FA, FB, FC, FD, FQ, FR)
    ekf = ExtendedKalmanFilter(_linear(FA, FB), _linear(FC, FD), FQ, FR)
    one_pass = ExtendedKalmanFilter(_linear(FA, FB), FC, FQ, FR)
    y = FY.copy()
    y[2] = np.nan
    assert_clean(kf.run(FU, y, np.zeros(2)))
    assert_clean(ekf.run(FU, y, np.zeros(2), np.eye(2)))
    assert_clean(one_pass.run(FU, y, np.zeros(2), np.eye(2)))
    y[3] = np.inf
    u = FU.copy()
    u[1] = np.nan
    for bad in ({"y": y}, {"u": u}, {"x_initial": [NAN, 0.0]}):
        args = {"u": FU, "y": FY, "x_initial": np.zeros(2), **bad}
        assert str(refused(kf.run, **args)).startswith(next(iter(bad)))
        assert str(refused(ekf.run, P_initial=np.eye(2), **args)).startswith(next(iter(bad)))
        assert str(refused(one_pass.run, P_initial=np.eye(2), **args)).startswith(
            next(iter(bad)))


def test_filter_without_a_stabilising_dare_solution_is_a_parameter_error():
    # an unstable mode (|z| = 2) that the output cannot see: no stabilising solution
    A = np.diag([0.5, 2.0])
    refused(SteadyStateKalmanFilter, A, FB, [[1.0, 0.0]], FD, FQ, FR)


# ---------------------------------------------------------- certificates and LMI blocks


def test_certified_decay_refuses_bad_arguments():
    from observer import certified_decay

    W = synthesize(TINY, "decay", 0.9).gains
    refused(certified_decay, TINY, W * np.nan, TINY.Qt)
    refused(certified_decay, TINY, W, TINY.Qt * 1j)
    refused(certified_decay, TINY, W, TINY.Qt, margin=INF)


def test_largest_certified_region_refuses_bad_arguments():
    from observer import largest_certified_region

    W = synthesize(TINY, "decay", 0.9).gains
    refused(largest_certified_region, TINY, W, lambda region: TINY.Qt, NAN, region_max=1.0)
    refused(largest_certified_region, TINY, W, lambda region: "Qt", 0.95, region_max=1.0)


def test_lmi_blocks_refuses_bad_arguments():
    from observer import lmi_blocks

    values = {"P": np.eye(TINY.n1), "L": np.zeros((TINY.q, TINY.n1, TINY.p))}
    refused(lmi_blocks, "decay", TINY, "0.9", values)
    refused(lmi_blocks, "decay", TINY, 0.9, {})
    refused(lmi_blocks, "decay", TINY, NAN, values)
    # the checks synthesize makes, through the same family_arguments
    refused(lmi_blocks, "nope", TINY, 0.9, values)
    refused(lmi_blocks, "decay", TINY, 0.9, values, relaxation="x")
    refused(lmi_blocks, "decay", "not a model", 0.9, values)
    refused(lmi_blocks, "meanvalue", TINY, 0.9, values)          # no vertices
    refused(lmi_blocks, "robust", TINY, 0.9, values)             # no plant
    refused(lmi_blocks, "lipschitz", TINY, 0.9, values)          # no constant


def test_steady_state_bias_refuses_bad_arguments():
    from observer import steady_state_bias

    W = synthesize(TINY, "decay", 0.9).gains
    plant = {"Qt": TINY.Qt, "Rt": TINY.Rt, "Tt": TINY.Tt, "U": TINY.U}
    mu, u, f = np.full(TINY.q, 1.0 / TINY.q), np.zeros(TINY.m), np.zeros(TINY.n1 - TINY.r)
    refused(steady_state_bias, TINY, W, {**plant, "Qt": TINY.Qt * np.nan}, mu, u, f)
    refused(steady_state_bias, TINY, W, {"Qt": TINY.Qt}, mu, u, f)
    refused(steady_state_bias, TINY, W, plant, np.full(TINY.q, 0.5 + 1.0 / TINY.q), u, f)
    refused(steady_state_bias, TINY, W * np.inf, plant, mu, u, f)
