"""Construction and validation of DescriptorTSModel, and model files."""

import dataclasses
import warnings

import numpy as np
import pytest
from model_factory import random_model

from observer import (
    ArgumentTypeError,
    AssumptionError,
    DescriptorTSModel,
    DimensionError,
    ModelError,
    ModelFileError,
    SignalError,
    augmented_model,
    check_assumptions,
    load_model,
    save_model_npz,
)

E3 = np.diag([1.0, 1.0, 0.0])
A_ok = np.array([[0.5, 0.1, 0.2], [0.0, 0.4, 0.1], [0.3, 0.1, -1.0]])
B_ok = np.array([[0.0], [1.0], [0.5]])
C_ok = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def test_shared_matrices_broadcast_to_every_rule():
    m = DescriptorTSModel.from_matrices(E3, np.stack([A_ok, A_ok]), B_ok, C_ok)
    assert (m.q, m.n, m.r, m.m, m.p, m.n_f) == (2, 3, 2, 1, 2, 0)
    assert m.B.shape == (2, 3, 1) and np.array_equal(m.B[0], m.B[1])
    assert m.D.shape == (2, 2, 1) and not m.D.any()


def test_non_square_A_is_a_dimension_error():
    with pytest.raises(DimensionError, match="square"):
        DescriptorTSModel.from_matrices(E3, np.zeros((1, 3, 2)), B_ok, C_ok)


def test_wrong_E_is_rejected():
    with pytest.raises(AssumptionError, match="diag"):
        DescriptorTSModel.from_matrices(np.diag([1.0, 0.0, 1.0]), A_ok, B_ok, C_ok)
    with pytest.raises(AssumptionError, match="rank"):
        DescriptorTSModel.from_matrices(np.eye(3), A_ok, B_ok, C_ok)
    with pytest.raises(DimensionError, match="E"):
        DescriptorTSModel.from_matrices(np.eye(2), A_ok, B_ok, C_ok)


def test_singular_and_ill_conditioned_A22_name_the_rule():
    bad = A_ok.copy()
    bad[2, 2] = 0.0
    with pytest.raises(AssumptionError, match="rule 2: A22"):
        DescriptorTSModel.from_matrices(E3, np.stack([A_ok, bad]), B_ok, C_ok)
    nearly = np.array([[0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 1.0], [0, 0, 1.0, 1.0 + 1e-13]])
    E4 = np.diag([1.0, 1.0, 0.0, 0.0])
    with pytest.raises(AssumptionError, match="ill conditioned"):
        DescriptorTSModel.from_matrices(E4, nearly, np.zeros((4, 1)), np.eye(4)[:2])


def test_mismatched_number_of_rules():
    with pytest.raises(DimensionError, match="number of rules"):
        DescriptorTSModel.from_matrices(
            E3, np.stack([A_ok, A_ok]), np.stack([B_ok] * 3), C_ok
        )


def test_wrong_fault_shape_names_the_matrix():
    with pytest.raises(DimensionError, match="Fs"):
        DescriptorTSModel.from_matrices(E3, A_ok, B_ok, C_ok, Fs=np.ones((3, 1)))


def test_nan_entries_rejected():
    bad = A_ok.copy()
    bad[0, 0] = np.nan
    with pytest.raises(ModelError, match="NaN"):
        DescriptorTSModel.from_matrices(E3, bad, B_ok, C_ok)


def test_assumption_checks_report_per_rule():
    model = random_model(3)
    report = check_assumptions(model)
    conditions = {c.condition for c in report.checks}
    assert len(conditions) == 5 and len(report.checks) == 5 * model.q
    # random_model draws A12, A22, C2 per rule: only the blending check may fail, and
    # only for rules other than the reference rule 1.
    assert {c.condition for c in report.failures} == {"exact blending of the reduced model (13)"}
    assert [c.rule for c in report.failures] == [2]


def test_blending_exact_when_algebraic_part_is_shared():
    base = random_model(3)
    A = base.A.copy()
    A[1, :, 3:] = A[0, :, 3:]  # share A12 and A22
    A[1, 3:, :3] = A[0, 3:, :3] + 0.1  # A21 may differ
    C = base.C.copy()
    C[1, :, 3:] = C[0, :, 3:]
    model = DescriptorTSModel.from_matrices(base.E, A, base.B, C, Fa=base.Fa, Fs=base.Fs)
    report = check_assumptions(model)
    assert report.ok, [str(c) for c in report.failures]


def test_undetectable_rule_is_named():
    # Rule 2 has an unstable mode (|z| = 1.5) on a state that no output sees.
    A1 = np.array([[0.5, 0.0, 0.0], [0.0, 0.4, 0.0], [0.0, 0.0, -1.0]])
    A2 = np.array([[0.5, 0.0, 0.0], [0.0, 1.5, 0.0], [0.0, 0.0, -1.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    model = DescriptorTSModel.from_matrices(E3, np.stack([A1, A2]), np.zeros((3, 1)), C)
    report = check_assumptions(model)
    fails = [c for c in report.failures if c.condition.startswith("detectability of (E")]
    assert [c.rule for c in fails] == [2]
    assert "1.5" in fails[0].detail
    with pytest.raises(AssumptionError, match="rule 2"):
        report.raise_if_failed()


def test_impulse_observability_holds_in_the_index_one_class():
    # The algebraic variable z3 feeds nothing back into Z1 and is not measured: its
    # impulsive behaviour is not observable (rank condition of Dai, Thm. 2-3.4).
    A = np.array([[0.5, 0.0, 0.0], [0.0, 0.4, 0.0], [0.0, 0.0, -1.0]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    model = DescriptorTSModel.from_matrices(E3, A, np.zeros((3, 1)), C)
    imp = [c for c in check_assumptions(model).checks if c.condition == "impulse observability"]
    # [[E,0],[A,E],[C,0]]: n + rank E = 5 is reached: A22 invertible makes it index one,
    # so the system is impulse-free and trivially impulse observable.
    assert all(c.ok for c in imp)


def test_toml_and_npz_round_trip(tmp_path):
    model = random_model(5)
    npz = tmp_path / "m.npz"
    save_model_npz(model, npz)
    back = load_model(npz)
    for key in ("E", "A", "B", "C", "D", "Fa", "Da", "Fs"):
        np.testing.assert_array_equal(getattr(back, key), getattr(model, key))
    toml = tmp_path / "m.toml"
    toml.write_text(
        "sample_time = 0.01\n"
        "E = [[1,0,0],[0,1,0],[0,0,0]]\n"
        "A = [[[0.5,0.1,0.2],[0,0.4,0.1],[0.3,0.1,-1]], [[0.5,0.1,0.2],[0,0.3,0.1],[0.3,0.1,-1]]]\n"
        "B = [[0],[1],[0.5]]\nC = [[1,0,0],[0,1,0]]\nFs = [[0],[1]]\n"
        'state_names = ["a", "b", "c"]\n'
    )
    m2 = load_model(toml)
    assert (m2.q, m2.n_s, m2.sample_time, m2.state_names) == (2, 1, 0.01, ("a", "b", "c"))


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("E = [[1,0],[0,0]]\nA = [[0.5,0],[0,-1]]\nB = [[0],[1]]\n", "missing required matrix 'C'"),
        ("E = [[1,0],[0,0]]\nA = [[0.5,0],[0,0]]\nB = [[0],[1]]\nC=[[1,0]]\n", "A22"),
        ("E = [[1,0],[0,0]]\nA = [[0.5,0],[0,-1]]\nB = [[0],[1]]\nC=[[1,0]]\nG=1\n", "unknown key"),
        ("E = [[1,0],[0,0]\n", "not valid TOML"),
    ],
)
def test_bad_model_files_name_the_file(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=match) as info:
        load_model(path)
    assert "bad.toml" in str(info.value)


def test_missing_model_file():
    with pytest.raises(ModelFileError, match="no such model file"):
        load_model("does/not/exist.toml")


# ------------------------------------------------------------- bad matrices (issue 10)
@pytest.mark.parametrize("key", ["E", "A", "B", "C"])
@pytest.mark.parametrize(
    "make_bad",
    [
        lambda m: np.asarray(m) * (1 + 1j),                 # complex
        lambda m: np.asarray(m) + 0j,                       # complex, zero imaginary part
        lambda m: {"value": np.asarray(m).tolist()},        # a mapping
        lambda m: "[[1, 0], [0, 0]]",                       # a string
        lambda m: np.asarray(m).astype(str),                # an array of strings
        lambda m: [[*np.asarray(m).tolist()[0], 1.0], *np.asarray(m).tolist()[1:]],  # ragged
        lambda m: np.where(np.eye(*np.shape(m)) > 0, np.nan, m),    # NaN on the diagonal
        lambda m: np.full(np.shape(m), np.inf),            # inf
    ],
    ids=["complex", "complex-zero-imag", "dict", "str", "strings", "ragged", "nan", "inf"],
)
def test_non_real_or_non_finite_matrix_is_refused_naming_it(key, make_bad):
    args = {"E": E3, "A": A_ok, "B": B_ok, "C": C_ok}
    args[key] = make_bad(args[key])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no ComplexWarning of a silent cast
        with pytest.raises(ModelError, match=f"^{key}:"):
            DescriptorTSModel.from_matrices(**args)


def test_e_with_huge_diagonal_is_an_assumption_error():
    # found by the fuzzer: the rank r was taken from trace(E) = 2e300 before E was checked
    with pytest.raises(AssumptionError, match="diag"):
        DescriptorTSModel.from_matrices(E3 * 1e300, A_ok, B_ok, C_ok)


@pytest.mark.parametrize("value", [np.nan, np.inf, -0.01, 0.0, "0.01", True, [0.01], 1j])
def test_sample_time_must_be_a_positive_finite_number(value):
    with pytest.raises(ModelError, match=r"^sample_time:"):
        DescriptorTSModel.from_matrices(E3, A_ok, B_ok, C_ok, sample_time=value)


@pytest.mark.parametrize("value", ["abc", 3, [1, 2, 3], [None, "b", "c"]])
def test_labels_must_be_a_sequence_of_strings(value):
    with pytest.raises(ModelError, match=r"^state_names:"):
        DescriptorTSModel.from_matrices(E3, A_ok, B_ok, C_ok, state_names=value)


def test_no_rule_or_no_output_is_a_dimension_error():
    with pytest.raises(DimensionError, match="at least one rule"):
        DescriptorTSModel.from_matrices(E3, np.zeros((0, 3, 3)), B_ok, C_ok)
    with pytest.raises(DimensionError, match="at least one output"):
        DescriptorTSModel.from_matrices(E3, A_ok, B_ok, np.zeros((0, 3)))


def test_elimination_overflow_is_a_model_error():
    # A12 A22^-1 A21 ~ 1e200 * 1e200 overflows although every entry is finite (eq. 8-10)
    big = A_ok.copy()
    big[:2, 2] = 1e200
    big[2, :2] = 1e200
    model = DescriptorTSModel.from_matrices(E3, big, B_ok, C_ok)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no RuntimeWarning: overflow
        with pytest.raises(ModelError, match="overflows"):
            augmented_model(model)


def test_hand_built_augmented_model_is_checked():
    aug = augmented_model(random_model(5))
    with pytest.raises(ModelError, match=r"^aug\.Qt:"):
        dataclasses.replace(aug, Qt=np.where(np.ones_like(aug.Qt) > 0, np.nan, aug.Qt))
    with pytest.raises(DimensionError, match=r"^aug\.Tt:"):
        dataclasses.replace(aug, Tt=aug.Tt[:, :, :-1])
    with pytest.raises(ModelError, match=r"^aug\.r:"):
        dataclasses.replace(aug, r=-1)


# ------------------------------------------------------------------ step and output
def test_step_and_output_refuse_bad_signals():
    model = DescriptorTSModel.from_matrices(E3, np.stack([A_ok, A_ok]), B_ok, C_ok)
    good = {"weights": [0.5, 0.5], "z": np.zeros(3), "u": [1.0]}
    for name, bad, error in [("weights", [np.nan, 1.0], SignalError),
                             ("weights", [1.0], DimensionError),
                             ("z", [np.inf, 0, 0], SignalError),
                             ("u", [np.nan], SignalError),
                             ("u", "1", ArgumentTypeError)]:
        args = {**good, name: bad}
        for fn in (model.step, model.output):
            with pytest.raises(error, match=f"^{name}:"):
                fn(args["weights"], args["z"], args["u"])


def test_step_with_a_singular_blended_a22_is_an_assumption_error():
    # A22 = -1 and +1 in the two rules: each is invertible, the 50/50 blend is 0
    A2 = A_ok.copy()
    A2[2, 2] = 1.0
    model = DescriptorTSModel.from_matrices(E3, np.stack([A_ok, A2]), B_ok, C_ok)
    with pytest.raises(AssumptionError, match="blended A22"):
        model.step([0.5, 0.5], np.zeros(3), [0.0])
    zc, _ = model.step([1.0, 0.0], np.ones(3), [0.0])
    # the algebraic row of rule 1 holds at the returned state: A21 z1 + A22 z2 + B2 u = 0
    np.testing.assert_allclose(A_ok[2] @ zc, 0.0, atol=1e-15)


def test_model_built_without_from_matrices_is_checked_too():
    good = DescriptorTSModel.from_matrices(E3, A_ok, B_ok, C_ok)
    fields = {k: getattr(good, k) for k in ("E", "A", "B", "C", "D", "Fa", "Da", "Fs")}
    with pytest.raises(ModelError, match=r"^A:"):
        DescriptorTSModel(**{**fields, "A": np.full((1, 3, 3), np.nan)})
    with pytest.raises(DimensionError, match=r"^B:"):
        DescriptorTSModel(**{**fields, "B": np.zeros((1, 2, 1))})
    singular = A_ok.copy()
    singular[2, 2] = 0.0  # A22 = 0: from_matrices refuses it; a direct build does not
    model = DescriptorTSModel(**{**fields, "A": singular[None]})
    with pytest.raises(AssumptionError, match="A22"):
        augmented_model(model)


def test_from_matrices_checks_each_matrix_once(monkeypatch):
    """One validator (observer.model_fields.checked_fields): from_matrices does not run
    the dataclass's own check again, and each given matrix is read once."""
    import observer.model_fields as fields

    calls, real_array = [], fields.real_array

    def counted(name, value, **kwargs):
        calls.append(name)
        return real_array(name, value, **kwargs)

    monkeypatch.setattr(fields, "real_array", counted)
    model = DescriptorTSModel.from_matrices(E3, np.stack([A_ok, 0.9 * A_ok]), B_ok, C_ok,
                                            Fa=B_ok)
    assert sorted(calls) == ["A", "B", "C", "E", "Fa"]
    calls.clear()
    again = DescriptorTSModel(**{f.name: getattr(model, f.name)
                                 for f in dataclasses.fields(model)})
    assert sorted(calls) == ["A", "B", "C", "D", "Da", "E", "Fa", "Fs"]  # the direct path
    assert np.array_equal(again.A, model.A) and again.state_names == model.state_names


def test_a_model_built_directly_refuses_a_non_square_A():
    model = DescriptorTSModel.from_matrices(E3, A_ok, B_ok, C_ok)
    values = {f.name: getattr(model, f.name) for f in dataclasses.fields(model)}
    with pytest.raises(DimensionError, match="A: each A_i must be square"):
        DescriptorTSModel(**{**values, "A": values["A"][:, :, :2]})


def test_check_assumptions_decomposes_the_model_once(monkeypatch):
    import observer.assumptions as assumptions

    calls, decompose = [], assumptions.decompose

    def counted(model):
        calls.append(model)
        return decompose(model)

    monkeypatch.setattr(assumptions, "decompose", counted)
    model = random_model(2, q=3)
    report = check_assumptions(model)
    assert len(calls) == 1
    detect = [c for c in report.checks if c.condition == "detectability of (E, A_i, C_i)"]
    assert detect == assumptions.check_detectability(model) and len(detect) == 3
