"""testbed.run.record: record.npz round trip, fault channels, and every malformed file refused."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pytest
from conftest_helpers import make_record

from testbed.errors import BadInputError
from testbed.run.record import ARRAY_NAMES, RunRecord

N = 40


@pytest.fixture
def record() -> RunRecord:
    return dataclasses.replace(make_record(N), fault_channels=("actuator", "sensor"))


def _arrays_and_labels(path) -> tuple[dict, dict]:
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files if k != "labels"}
        labels = json.loads(str(data["labels"]))
    return arrays, labels


def _rewrite(path, arrays: dict, labels) -> None:
    np.savez_compressed(path, **arrays, labels=labels if isinstance(labels, str)
                        else json.dumps(labels))


def test_round_trip_keeps_arrays_labels_and_channels(tmp_path, record):
    path = tmp_path / "record.npz"
    record.save_npz(path)
    back = RunRecord.load_npz(path)
    for name in ARRAY_NAMES:
        np.testing.assert_array_equal(getattr(back, name), getattr(record, name))
    assert back.windows == record.windows
    assert back.fault_channels == ("actuator", "sensor")
    assert back.meta == record.meta and back.fault_names == record.fault_names


def test_a_fault_channel_is_stored_once_per_column(tmp_path, record):
    """The channel is the column's (labels.fault_channels); a window names only its fault."""
    path = tmp_path / "record.npz"
    record.save_npz(path)
    labels = _arrays_and_labels(path)[1]
    assert labels["fault_channels"] == ["actuator", "sensor"]
    assert all("channel" not in w for w in labels["windows"])
    assert record.fault_channel("fs") == "sensor" and record.fault_channel("fa") == "actuator"
    unknown = dataclasses.replace(record, fault_channels=())
    assert unknown.fault_channel("fa") is None  # nobody said: no guess from the name
    unknown.save_npz(path)
    assert RunRecord.load_npz(path).fault_channels == ()


def _corruptions():
    """(id, change (arrays, labels) in place or return new labels, message pattern)."""
    def drop(name):
        def corrupt(arrays, labels):
            del arrays[name]

        return corrupt

    def set_labels(key, value):
        return lambda a, lab: lab.__setitem__(key, value)

    cases = [(f"no {name}", drop(name), rf"lacks the array '{name}'") for name in ARRAY_NAMES]
    cases += [
        ("no labels", lambda a, lab: "__drop_labels__", r"lacks the array 'labels'"),
        ("labels not JSON", lambda a, lab: "{not json", r"labels: not valid JSON"),
        ("labels a list", lambda a, lab: "[]", r"labels: expected a JSON object"),
        ("state_names missing", lambda a, lab: lab.pop("state_names"),
         r"labels: state_names: missing"),
        ("fault_names a string", set_labels("fault_names", "fa"),
         r"labels: fault_names: expected a list"),
        ("window kind unknown", lambda a, lab: lab["windows"][0].update(kind="spike"),
         r"labels: windows\[0\]\.kind: expected one of"),
        ("window of an unknown fault", lambda a, lab: lab["windows"][0].update(name="fx"),
         r"windows: fault 'fx' is not one of"),
        # the channel is stored once, per fault column: a window holding one is refused
        ("window with a channel", lambda a, lab: lab["windows"][0].update(channel="actuator"),
         r"labels: windows\[0\]\.channel: unknown field"),
        ("t two-dimensional", lambda a, lab: a.update(t=a["t"][:, None]), r"t: expected a"),
        ("z_est one row short", lambda a, lab: a.update(z_est=a["z_est"][:-1]),
         r"z_est: expected shape \(40, 6\)"),
        ("f_est one column short", lambda a, lab: a.update(f_est=a["f_est"][:, :1]),
         r"f_est: expected shape \(40, 2\)"),
        ("mu_est other width", lambda a, lab: a.update(mu_est=a["mu_est"][:, :1]),
         r"mu_est: expected shape"),
        ("y text", lambda a, lab: a.update(y=np.full(a["y"].shape, "x")),
         r"y: expected a numeric array"),
        ("extra string array", lambda a, lab: a.update(notes=np.array("x")),
         r"notes: unknown array"),
        ("extra object array", lambda a, lab: a.update(blob=np.array([None], dtype=object)),
         r"blob: unknown array"),
        ("units short", lambda a, lab: lab["state_units"].pop() and None,
         r"state_units: expected one"),
    ]
    return cases


@pytest.mark.parametrize("case", _corruptions(), ids=lambda c: c[0])
def test_malformed_record_is_one_line_naming_the_file(tmp_path, record, case):
    _, corrupt, pattern = case
    path = tmp_path / "record.npz"
    record.save_npz(path)
    arrays, labels = _arrays_and_labels(path)
    new_labels = corrupt(arrays, labels)
    if isinstance(new_labels, str) and new_labels == "__drop_labels__":
        np.savez_compressed(path, **arrays)
    else:
        _rewrite(path, arrays, new_labels if isinstance(new_labels, str) else labels)
    with pytest.raises(BadInputError) as info:
        RunRecord.load_npz(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    assert re.search(pattern, message), message


@pytest.mark.parametrize("content", [b"", b"not a zip", b"PK\x03\x04truncated"], ids=repr)
def test_not_an_npz(tmp_path, content):
    path = tmp_path / "record.npz"
    path.write_bytes(content)
    with pytest.raises(BadInputError, match=rf"^{re.escape(str(path))}: "):
        RunRecord.load_npz(path)


def test_single_array_file(tmp_path):
    path = tmp_path / "record.npy"
    np.save(path, np.zeros(3))
    with pytest.raises(BadInputError, match=r"not an \.npz archive"):
        RunRecord.load_npz(path)


def test_missing_file(tmp_path):
    with pytest.raises(BadInputError, match=r"not a readable record\.npz"):
        RunRecord.load_npz(tmp_path / "absent.npz")
