"""Dataclasses read from and written to JSON with their types checked, field by field.

A dataclass whose fields are ``bool``, ``int``, ``float``, ``str``, ``Literal[...]``,
``list[X]``, ``tuple[X, ...]``, ``dict[str, X]``, ``X | None`` or another such dataclass
is turned into plain JSON types by :func:`encode` (keys in field order) and read back by
:func:`decode`, which raises :class:`~testbed.errors.BadInputError` with one line naming the
source and the field (``runs/a/summary.json: faults[3].settle_time_s: expected a number or
null, got a string``) for a missing, mistyped or unknown field. A JSON integer is accepted
where a number is expected (JSON has one number type); a boolean is never a number.

Field metadata: ``{"key": "pass"}`` maps a field to a JSON key that is no Python name;
:data:`OPTIONAL` marks a field that is left out of the JSON when ``None`` (and read as
``None`` when absent). Subclass :class:`JsonSection` for ``to_dict``/``from_dict``.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from functools import cache
from pathlib import Path
from typing import Any, Literal, TypeVar

import numpy as np

from testbed.errors import BadInputError

__all__ = ["OPTIONAL", "JsonSection", "decode", "encode"]

OPTIONAL = {"optional": True}
"""Field metadata: the key is left out of the JSON when the value is ``None``."""

_S = TypeVar("_S")


@cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _json_key(f: dataclasses.Field) -> str:
    return f.metadata.get("key", f.name)


def _type_name(tp: Any) -> str:
    """What a value of type ``tp`` looks like in JSON, for error messages."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if tp is type(None):
        return "null"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in args)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in args)
    if origin in (list, tuple):
        return "a list"
    if origin is dict or dataclasses.is_dataclass(tp):
        return "an object"
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(
        tp, getattr(tp, "__name__", str(tp))
    )


def _json_type(value: Any) -> str:
    if value is None:
        return "null"
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "an object"}.get(type(value), type(value).__name__)


class _Mismatch(Exception):
    """Raised inside the decoder; turned into a BadInputError by :func:`decode`."""

    def __init__(self, where: str, message: str):
        super().__init__(where, message)
        self.where, self.message = where, message


def _expect(tp: Any, value: Any, where: str) -> _Mismatch:
    return _Mismatch(where, f"expected {_type_name(tp)}, got {_json_type(value)}")


def _decode_scalar(tp: Any, value: Any, where: str) -> Any:
    if tp is bool and isinstance(value, bool):
        return value
    if tp is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if tp is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    if tp is str and isinstance(value, str):
        return value
    if tp is Any:
        return value
    raise _expect(tp, value, where)


def _decode(tp: Any, value: Any, where: str) -> Any:
    """``value`` (parsed JSON) checked against the type hint ``tp``."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        if len(options) == 1:  # ``X | None``: report a problem inside X where it is
            try:
                return _decode(options[0], value, where)
            except _Mismatch as exc:
                if exc.where != where:
                    raise
                raise _expect(tp, value, where) from None
        for option in options:
            try:
                return _decode(option, value, where)
            except _Mismatch:
                continue
        raise _expect(tp, value, where)
    if origin is Literal:
        if isinstance(value, str) and value in args:
            return value
        raise _Mismatch(where, f"expected {_type_name(tp)}, got {value!r}")
    if origin is list or origin is tuple:
        if not isinstance(value, list):
            raise _expect(tp, value, where)
        items = [_decode(args[0], v, f"{where}[{i}]") for i, v in enumerate(value)]
        return items if origin is list else tuple(items)
    if origin is dict:
        if not isinstance(value, dict):
            raise _expect(tp, value, where)
        return {k: _decode(args[1], v, f"{where}.{k}") for k, v in value.items()}
    if dataclasses.is_dataclass(tp):
        return _decode_dataclass(tp, value, where)
    return _decode_scalar(tp, value, where)


def _decode_dataclass(cls: type[_S], value: Any, where: str) -> _S:
    if not isinstance(value, dict):
        raise _Mismatch(where, f"expected a JSON object, got {_json_type(value)}")
    prefix = f"{where}." if where else ""
    hints = _hints(cls)
    known = {_json_key(f) for f in dataclasses.fields(cls)}
    unknown = [k for k in value if k not in known]
    if unknown:
        raise _Mismatch(f"{prefix}{unknown[0]}", "unknown field")
    kwargs = {}
    for f in dataclasses.fields(cls):
        key = _json_key(f)
        if key not in value:
            if f.metadata.get("optional"):
                kwargs[f.name] = None
                continue
            raise _Mismatch(f"{prefix}{key}", "missing")
        kwargs[f.name] = _decode(hints[f.name], value[key], f"{prefix}{key}")
    return cls(**kwargs)


def decode(cls: type[_S], data: Any, source: str | Path | None = None) -> _S:
    """``data`` (parsed JSON) checked and converted to the dataclass ``cls``.

    Raises
    ------
    BadInputError
        ``"<source>: <field>: <problem>"`` on one line.
    """
    try:
        return _decode_dataclass(cls, data, "")
    except _Mismatch as exc:
        # a key may hold any character: escape control characters so the message is one line
        where = exc.where.encode("unicode_escape").decode("ascii")
        where = f"{where}: " if where else ""
        raise BadInputError(f"{source or 'input'}: {where}{exc.message}") from None


def encode(value: Any) -> Any:
    """Plain JSON types: dataclasses become dicts in field order (optional ``None`` left
    out), tuples and arrays lists, numpy scalars Python scalars."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {}
        for f in dataclasses.fields(value):
            v = getattr(value, f.name)
            if v is None and f.metadata.get("optional"):
                continue
            out[_json_key(f)] = encode(v)
        return out
    if isinstance(value, (list, tuple)):
        return [encode(v) for v in value]
    if isinstance(value, dict):
        return {k: encode(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):  # numpy scalars (np.bool_ is no bool): plain Python
        return value.item()
    return value


class JsonSection:
    """``to_dict``/``from_dict`` for a dataclass of JSON fields (see the module docstring)."""

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of this section, keys in field order."""
        return encode(self)

    @classmethod
    def from_dict(cls: type[_S], data: Any, source: str | Path | None = None) -> _S:
        """Check and convert a parsed JSON object.

        Raises
        ------
        BadInputError
            One line ``"<source>: <field>: <problem>"`` for a missing, mistyped or unknown
            field.
        """
        return decode(cls, data, source)
