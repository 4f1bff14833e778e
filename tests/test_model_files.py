"""Bad model files (``observer.io``, ``.toml`` and ``.npz``): every class of bad input is
refused with a ModelError whose message is one line naming the file and the key.

Each class is tested in both formats where the format can express it (TOML has no
complex numbers; ``.npz`` has no tables), with several members of the class.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from observer import (
    DescriptorTSModel,
    ModelError,
    ModelFileError,
    load_mean_value_vertices,
    load_model,
    save_model_npz,
)

E3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]]
A3 = [[0.5, 0.1, 0.2], [0.0, 0.4, 0.1], [0.3, 0.1, -1.0]]
B3 = [[0.0], [1.0], [0.5]]
C3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]
GOOD = {"sample_time": 0.01, "E": E3, "A": A3, "B": B3, "C": C3}


def _toml_value(value) -> str:
    """The TOML spelling of a number, string, bool or nested list (enough for these tests)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(value)


def write_toml(tmp_path: Path, data: dict, name: str = "model.toml") -> Path:
    path = tmp_path / name
    path.write_text("".join(f"{k} = {_toml_value(v)}\n" for k, v in data.items()))
    return path


def write_npz(tmp_path: Path, data: dict, name: str = "model.npz") -> Path:
    path = tmp_path / name
    np.savez(path, **{k: np.asarray(v) for k, v in data.items()})
    return path


def with_changes(**changes) -> dict:
    """GOOD with keys replaced (a value of None removes the key)."""
    data = {**GOOD, **changes}
    return {k: v for k, v in data.items() if v is not None}


def assert_refused(path: Path, key: str, error=ModelFileError):
    """The load fails with ``error``, one line, naming the file and the key, no warning."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # e.g. numpy's ComplexWarning on a silent cast
        with pytest.raises(error) as info:
            load_model(path)
    message = str(info.value)
    assert "\n" not in message
    assert str(path) in message and key in message, message
    return message


# ---------------------------------------------------------------- the good file loads
@pytest.mark.parametrize("writer", [write_toml, write_npz])
def test_the_reference_file_loads(tmp_path, writer):
    model = load_model(writer(tmp_path, GOOD))
    assert (model.q, model.n, model.r, model.m, model.p) == (1, 3, 2, 1, 2)
    assert model.sample_time == 0.01
    np.testing.assert_array_equal(model.A[0], A3)


def test_saved_model_round_trips(tmp_path):
    model = load_model(write_toml(tmp_path, {**GOOD, "state_names": ["a", "b", "c"]}))
    save_model_npz(model, tmp_path / "again.npz")
    back = load_model(tmp_path / "again.npz")
    assert back.state_names == ("a", "b", "c") and back.sample_time == model.sample_time
    for key in ("E", "A", "B", "C", "D", "Fa", "Da", "Fs"):
        np.testing.assert_array_equal(getattr(back, key), getattr(model, key))


# ---------------------------------------------------------------------- sample_time
BAD_SAMPLE_TIMES = [float("nan"), -0.01, 0.0, float("inf"), float("-inf"), "0.01", True,
                    [0.01]]


@pytest.mark.parametrize("value", BAD_SAMPLE_TIMES, ids=repr)
def test_bad_sample_time_in_toml(tmp_path, value):
    assert_refused(write_toml(tmp_path, with_changes(sample_time=value)), "sample_time")


@pytest.mark.parametrize("value", BAD_SAMPLE_TIMES, ids=repr)
def test_bad_sample_time_in_npz(tmp_path, value):
    assert_refused(write_npz(tmp_path, with_changes(sample_time=value)), "sample_time")


# ------------------------------------------------------------- matrices: not numbers
@pytest.mark.parametrize(
    "value",
    [
        "abc",                                   # a string
        [[1.0, "x", 0.0]],                       # a string among numbers
        [[1.0, 0.0], [1.0]],                     # ragged
        {"a": 1},                                # a table
        [[1.0, True, 0.0]] * 3,                  # a TOML boolean (numpy would read 1.0)
        [],                                      # empty
    ],
    ids=["string", "mixed", "ragged", "table", "boolean", "empty"],
)
def test_non_numeric_matrix_in_toml(tmp_path, value):
    assert_refused(write_toml(tmp_path, with_changes(A=value)), "A", error=ModelError)


@pytest.mark.parametrize(
    "value",
    [np.array([["a", "b", "c"]] * 3), np.array(A3) * (1 + 1j), np.array(A3) + 0j,
     np.array(A3) > 0],
    ids=["strings", "complex", "complex-real-valued", "booleans"],
)
def test_non_real_matrix_in_npz(tmp_path, value):
    message = assert_refused(write_npz(tmp_path, with_changes(A=value)), "A")
    if value.dtype.kind == "c":
        assert "complex" in message


@pytest.mark.parametrize("key", ["E", "A", "B", "C"])
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), float("-inf")])
@pytest.mark.parametrize("writer", [write_toml, write_npz])
def test_non_finite_matrix_entry(tmp_path, key, bad, writer):
    matrix = [list(row) for row in GOOD[key]]
    matrix[0][0] = bad
    assert_refused(writer(tmp_path, with_changes(**{key: matrix})), key)


# ------------------------------------------------------------------- keys and labels
@pytest.mark.parametrize("key", ["E", "A", "B", "C"])
@pytest.mark.parametrize("writer", [write_toml, write_npz])
def test_missing_required_matrix_is_named(tmp_path, key, writer):
    assert_refused(writer(tmp_path, with_changes(**{key: None})), repr(key))


@pytest.mark.parametrize("writer", [write_toml, write_npz])
def test_unknown_key_is_named(tmp_path, writer):
    assert_refused(writer(tmp_path, with_changes(Q=[[1.0]])), "'Q'")


@pytest.mark.parametrize("value", [5, [1, 2, 3], "abc"], ids=repr)
def test_labels_must_be_strings(tmp_path, value):
    path = write_toml(tmp_path, with_changes(state_names=value))
    assert_refused(path, "state_names", error=ModelError)


@pytest.mark.parametrize("writer", [write_toml, write_npz])
def test_wrong_number_of_labels_is_named(tmp_path, writer):
    assert_refused(writer(tmp_path, with_changes(output_names=["only_one"])), "output_names",
                   error=ModelError)


def test_shape_errors_name_file_and_matrix(tmp_path):
    assert_refused(write_toml(tmp_path, with_changes(B=[[1.0], [0.0]])), "B", error=ModelError)


# ------------------------------------------------------------------- unreadable files
def test_missing_file_and_wrong_suffix(tmp_path):
    assert_refused(tmp_path / "absent.toml", "no such model file")
    (tmp_path / "model.json").write_text("{}")
    assert_refused(tmp_path / "model.json", "unsupported")
    assert_refused(tmp_path, "no such model file")  # a directory


@pytest.mark.parametrize(
    ("name", "content"),
    [("bad.toml", b"A = [[1, 2]\n"), ("bin.toml", b"\xff\xfe\x00A"),
     ("bad.npz", b"not a zip"), ("empty.npz", b"")],
)
def test_unparsable_files(tmp_path, name, content):
    path = tmp_path / name
    path.write_bytes(content)
    assert_refused(path, "not")


def test_npy_renamed_npz_is_refused(tmp_path):
    np.save(tmp_path / "a.npy", np.eye(3))
    (tmp_path / "a.npy").rename(tmp_path / "a.npz")
    assert_refused(tmp_path / "a.npz", "npz")


# ------------------------------------------------------------- mean-value vertices
@pytest.mark.parametrize(
    "vertices",
    [np.ones((2, 2, 2)) * 1j, np.full((2, 2, 2), np.nan), np.ones((2, 3, 3)),
     np.array([[["a", "b"], ["c", "d"]]])],
    ids=["complex", "nan", "shape", "strings"],
)
def test_bad_mean_value_vertices(tmp_path, vertices):
    path = write_npz(tmp_path, {**GOOD, "mean_value_vertices": vertices})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ModelFileError, match="mean_value_vertices") as info:
            load_mean_value_vertices(path, n1=2)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_good_mean_value_vertices(tmp_path):
    vertices = np.stack([np.eye(2), 0.5 * np.eye(2)])
    path = write_npz(tmp_path, {**GOOD, "mean_value_vertices": vertices})
    np.testing.assert_array_equal(load_mean_value_vertices(path, n1=2), vertices)
    assert load_mean_value_vertices(write_npz(tmp_path, GOOD, "plain.npz"), n1=2) is None


def test_save_refuses_what_is_not_a_model(tmp_path):
    model = DescriptorTSModel.from_matrices(E3, A3, B3, C3)
    with pytest.raises(TypeError, match="model"):
        save_model_npz({"E": E3}, tmp_path / "m.npz")
    with pytest.raises(ModelFileError, match="cannot write"):
        save_model_npz(model, tmp_path / "no_such_dir" / "m.npz")


def test_a_model_and_its_vertices_come_from_one_read(tmp_path, monkeypatch):
    import observer.io as io

    vertices = np.stack([np.eye(2), 0.5 * np.eye(2)])
    path = write_npz(tmp_path, {**GOOD, "mean_value_vertices": vertices})
    reads, read = [], io._read_mapping

    def counted(p):
        reads.append(p)
        return read(p)

    monkeypatch.setattr(io, "_read_mapping", counted)
    model, got = io.load_model_and_vertices(path)
    assert len(reads) == 1
    np.testing.assert_array_equal(got, vertices)
    np.testing.assert_array_equal(model.A, load_model(path).A)
    assert io.load_model_and_vertices(write_npz(tmp_path, GOOD, "plain.npz"))[1] is None
    bad = write_npz(tmp_path, {**GOOD, "mean_value_vertices": np.eye(3)[None]}, "bad.npz")
    with pytest.raises(ModelFileError, match=r"mean_value_vertices.*\(2, 2\)"):
        io.load_model_and_vertices(bad)
