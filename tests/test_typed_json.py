"""testbed.typed_json: the codec under the summary and the record labels.

A made-up section with every supported kind of field checks the rules the summary relies
on (order, optional keys, renamed keys, numbers); a property test feeds arbitrary JSON to
``RunSummary.from_dict`` and checks that only a summary or a BadInputError comes out.
"""

from __future__ import annotations

import copy
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import pytest
from conftest_helpers import make_record
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from summary_factory import make_run_summary

from testbed.errors import BadInputError
from testbed.run.summary import RunSummary
from testbed.typed_json import OPTIONAL, JsonSection, decode, encode


@dataclass
class Inner(JsonSection):
    level: Literal["low", "high"]
    values: tuple[float, ...]


@dataclass
class Section(JsonSection):
    name: str
    count: int
    ratio: float
    ok: bool = field(metadata={"key": "pass"})
    inner: Inner
    by_name: dict[str, Inner]
    either: int | str
    maybe: float | None
    extra: Inner | None = field(default=None, metadata=OPTIONAL)


def _example() -> dict:
    return {"name": "a", "count": 2, "ratio": 0.5, "pass": True,
            "inner": {"level": "low", "values": [1.0, 2.5]},
            "by_name": {"x": {"level": "high", "values": []}},
            "either": "two", "maybe": None}


def test_round_trip_keeps_order_and_renamed_keys():
    data = _example()
    section = Section.from_dict(data)
    assert section.ok is True and section.inner.values == (1.0, 2.5)
    assert list(section.to_dict()) == list(data) and section.to_dict() == data


def test_optional_left_out_when_none():
    data = _example()
    section = Section.from_dict(data)
    assert section.extra is None
    out = section.to_dict()
    assert "extra" not in out
    section.extra = Inner("high", (3.0,))
    assert section.to_dict()["extra"] == {"level": "high", "values": [3.0]}


def test_union_of_two_types_and_integers_as_numbers():
    data = _example()
    data.update(either=3, ratio=1)
    section = Section.from_dict(data)
    assert section.either == 3 and section.ratio == 1.0 and isinstance(section.ratio, float)
    data["either"] = 1.5
    with pytest.raises(BadInputError, match="either: expected an integer or a string, got a"):
        Section.from_dict(data, source="f.json")


def test_encode_turns_numpy_into_python():
    out = encode({"a": np.float64(0.25), "b": np.bool_(True), "c": np.arange(3),
                  "d": (np.int64(4),)})
    assert out == {"a": 0.25, "b": True, "c": [0, 1, 2], "d": [4]}
    assert type(out["b"]) is bool and json.dumps(out)


def test_decode_error_names_source_and_nested_field():
    data = _example()
    data["by_name"]["x"]["values"] = [1.0, "2"]
    with pytest.raises(BadInputError) as info:
        decode(Section, data, source=Path("dir/f.json"))
    assert str(info.value) == "dir/f.json: by_name.x.values[1]: expected a number, got a string"


# ---------------------------------------------------------------------- property test

_json = st.recursive(
    st.none() | st.booleans() | st.integers(-10**6, 10**6) | st.floats(allow_nan=True)
    | st.text(max_size=5),
    lambda children: st.lists(children, max_size=3)
    | st.dictionaries(st.text(max_size=8), children, max_size=3),
    max_leaves=12,
)


@pytest.fixture(scope="module")
def valid() -> dict:
    return make_run_summary(make_record(40)).to_dict()


def _paths(data, prefix=()):
    """Every (path) to a value inside ``data``."""
    yield prefix
    if isinstance(data, dict):
        for k, v in data.items():
            yield from _paths(v, (*prefix, k))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            yield from _paths(v, (*prefix, i))


@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_any_json_gives_a_summary_or_one_bad_input(valid, data):
    """Replace any one value of a valid summary by arbitrary JSON: never another exception."""
    paths = list(_paths(valid))[1:]
    path = data.draw(st.sampled_from(paths))
    value = data.draw(_json)
    broken = copy.deepcopy(valid)
    target = broken
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    try:
        summary = RunSummary.from_dict(broken, source="s.json")
    except BadInputError as exc:
        message = str(exc)
        assert message.startswith("s.json: ") and "\n" not in message
    else:
        # An optional section set to null is read as absent and left out when written.
        assert summary.to_dict() == _without_null(broken, path) or _has_nan(value)  # NaN != NaN


def _without_null(data: dict, path: tuple) -> dict:
    """``data`` with the key at ``path`` removed when its value is None and the field is
    optional (left out of the JSON when None), else ``data``."""
    target = data
    for key in path[:-1]:
        target = target[key]
    if isinstance(target, dict) and target.get(path[-1], 0) is None \
            and path[-1] in _OPTIONAL_KEYS:
        out = copy.deepcopy(data)
        t = out
        for key in path[:-1]:
            t = t[key]
        del t[path[-1]]
        return out
    return data


def _optional_keys() -> set[str]:
    """JSON keys of every field marked OPTIONAL (left out when None) in the summary."""
    import dataclasses

    from testbed.run import summary as module

    keys = set()
    for cls in vars(module).values():
        if dataclasses.is_dataclass(cls):
            keys |= {f.metadata.get("key", f.name) for f in dataclasses.fields(cls)
                     if f.metadata.get("optional")}
    assert keys  # the rule below is vacuous without optional fields
    return keys


_OPTIONAL_KEYS = _optional_keys()


@settings(max_examples=200, deadline=None)
@given(value=_json)
def test_any_json_document(value):
    try:
        RunSummary.from_dict(value, source="s.json")
    except BadInputError as exc:
        assert str(exc).startswith("s.json: ")


def _has_nan(value) -> bool:
    return isinstance(value, float) and value != value


def test_a_key_with_a_newline_gives_one_line(valid):
    """An unknown key holding a control character is escaped: the message stays one line
    (found by the property test above with the key '\\n')."""
    broken = copy.deepcopy(valid)
    broken["faults"][0] = {"\n": None}
    with pytest.raises(BadInputError) as info:
        RunSummary.from_dict(broken, source="s.json")
    assert "\n" not in str(info.value) and "\\n" in str(info.value)
