"""The run summary (``summary.json``) as typed dataclasses, defined in one place.

:class:`RunSummary` is what the runner builds at the end of a run, what ``testbed run``
prints and writes, and what ``testbed report`` reads back. Every section is a small frozen
dataclass; the field order is the key order of the JSON file.

* :meth:`RunSummary.to_dict` gives the JSON object (plain ``dict``/``list``/``float``/
  ``str``/``None``), key for key and in the order ``summary.json`` has always had.
* :meth:`RunSummary.from_dict` checks every field's type and raises
  :class:`~testbed.errors.BadInputError` naming the file and the field
  (``runs/paper/summary.json: faults[3].settle_time_s: expected a number or null, got
  str``) for a missing field, a field of the wrong type, or a field it does not know.
  ``from_dict(d).to_dict() == d`` for every valid ``d``.

Adding a section
----------------
Write a dataclass for it, add it to the parent with a default of ``None`` and the
metadata ``OPTIONAL`` (``field(default=None, metadata=OPTIONAL)``): it is then absent
from the JSON when ``None``, so older summaries still load and today's keys are unchanged.
Python keywords and other awkward keys are mapped with ``metadata={"key": "pass"}``.
"""

from __future__ import annotations

import dataclasses
import json
import math
import types
import typing
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any, Literal, TypeVar

from testbed.errors import BadInputError

__all__ = [
    "OPTIONAL",
    "FaultEvent",
    "ObserverSettings",
    "PlantSummary",
    "RunSummary",
    "SignalMetrics",
    "SynthesisSummary",
    "Timing",
    "load_summary",
]

OPTIONAL = {"optional": True}
"""Field metadata: the key is left out of the JSON when the value is ``None``."""

_S = TypeVar("_S")


# --------------------------------------------------------------------------- codec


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
    """Raised inside the decoder; turned into a BadInputError by :func:`_decode_root`."""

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
        raise _Mismatch(where or "summary", f"expected a JSON object, got {_json_type(value)}")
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


def _decode_root(cls: type[_S], data: Any, source: str | Path | None) -> _S:
    try:
        return _decode_dataclass(cls, data, "")
    except _Mismatch as exc:
        raise BadInputError(f"{source or 'summary'}: {exc.where}: {exc.message}") from None


def _encode(value: Any) -> Any:
    """Plain JSON types; dataclasses become dicts in field order (optional ``None`` left out)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        out = {}
        for f in dataclasses.fields(value):
            v = getattr(value, f.name)
            if v is None and f.metadata.get("optional"):
                continue
            out[_json_key(f)] = _encode(v)
        return out
    if isinstance(value, (list, tuple)):
        return [_encode(v) for v in value]
    if isinstance(value, dict):
        return {k: _encode(v) for k, v in value.items()}
    return value


class _Section:
    """``to_dict``/``from_dict`` for a summary dataclass (see the module docstring)."""

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of this section, keys in field order."""
        return _encode(self)

    @classmethod
    def from_dict(cls: type[_S], data: Any, source: str | Path | None = None) -> _S:
        """Check and convert a parsed JSON object.

        Raises
        ------
        BadInputError
            One line ``"<source>: <field>: <problem>"`` for a missing, mistyped or unknown
            field.
        """
        return _decode_root(cls, data, source)


# --------------------------------------------------------------------------- sections


@dataclass
class SynthesisSummary(_Section):
    """One LMI synthesis (:class:`observer.SynthesisResult` without the Lyapunov matrices).

    ``gains[j]`` is ``W_j`` (eq. 33), rows named by ``gain_rows`` (the augmented state
    ``X1``), columns by ``gain_columns`` (the outputs).
    """

    method: str
    beta: float
    margin: float
    relaxation: str
    feasible: bool
    status: str
    solver: str
    reason: str | None
    gains: list[list[list[float]]] | None
    achieved_decay: float | None
    psi_radii: list[list[float]] | None
    max_block_eigenvalue: float | None
    worst_block: list[int] | None
    condition_number: float | None
    kappa: float | None
    ultimate_bound_gain: float | None
    lipschitz_constant: float | None
    n_blocks: int
    block_size: int
    n_variables: int
    build_time_s: float
    compile_time_s: float
    solve_time_s: float
    findings: list[str]
    gain_rows: list[str]
    gain_columns: list[str]

    @classmethod
    def from_result(cls, result: Any, rows: list[str], columns: list[str]) -> SynthesisSummary:
        """From a :class:`observer.SynthesisResult` and the gains' row and column names."""
        data = {k: v for k, v in result.to_dict().items() if k != "lyapunov"}
        data["gain_rows"] = list(rows)
        data["gain_columns"] = list(columns)
        return cls.from_dict(data, source="SynthesisResult")


@dataclass
class FaultEvent(_Section):
    """The settling of one fault event (an onset or an end), see :mod:`testbed.metrics`.

    ``onset_s`` is the time of the *event*: the window's end for ``event == "end"`` (the
    JSON key keeps its historical name; :attr:`time_s` says what it is).
    """

    name: str
    kind: Literal["step", "ramp", "stuck"]
    event: Literal["onset", "end"]
    onset_s: float
    magnitude: float
    band: float
    settle_time_s: float | None
    settle_bound_s: float | None
    passed: bool = field(metadata={"key": "pass"})

    @property
    def time_s(self) -> float:
        """When the event happens: the fault's onset or its end."""
        return self.onset_s

    @property
    def settled(self) -> bool:
        """True when the estimate entered the band and stayed there."""
        return self.settle_time_s is not None and math.isfinite(self.settle_time_s)


@dataclass
class SignalMetrics(_Section):
    """Error of one state or fault estimate over the run (see :mod:`testbed.metrics`)."""

    rmse: float
    max_abs_error_after_settling: float | None
    bound: float | None
    passed: bool = field(metadata={"key": "pass"})


@dataclass
class PlantSummary(_Section):
    """The MuJoCo plant: model file, integrator, timestep, the parameters read from it."""

    mjcf: str
    integrator: str
    timestep_s: float
    parameters: dict[str, float]


@dataclass
class ObserverSettings(_Section):
    """The scenario's ``[observer]`` table as the run used it."""

    method: str
    beta: float
    link_angle_bound_rad: float
    relaxation: str
    margin: float
    discretisation: str
    premise: str
    initial_estimate: list[float] | None


@dataclass
class Timing(_Section):
    """Wall-clock seconds (not deterministic, unlike everything else in the summary)."""

    wall_s: float
    simulate_s: float
    synthesis_s: float


@dataclass
class RunSummary(_Section):
    """Everything ``summary.json`` holds about one run.

    Attributes
    ----------
    passed : bool
        The run's verdict (JSON key ``pass``).
    paper_theorem : SynthesisSummary or None
        Theorem (31) of the paper solved for this model; absent from the JSON when None.
    certified_region_ok : bool or None
        Method ``lipschitz`` only: the link angle stayed in the certificate's region.
    max_premise_mismatch : float or None
        ``max |mu_true - mu_est|``; None without an observer.
    failure : str or None
        Why the run failed before its bounds were checked; absent when None.
    recording : str or None
        The ``.rrd`` written beside the summary (added by ``testbed run``); absent when None.
    """

    scenario: str
    scenario_file: str
    description: str
    expect: Literal["pass", "fail"]
    passed: bool = field(metadata={"key": "pass"})
    seed: int
    synthesis: SynthesisSummary
    paper_theorem: SynthesisSummary | None = field(metadata=OPTIONAL)
    faults: list[FaultEvent]
    signals: dict[str, SignalMetrics]
    sector_ok: bool
    max_abs_link_angle: float
    certified_region_ok: bool | None
    max_premise_mismatch: float | None
    mujoco_warnings: list[str]
    plant: PlantSummary
    observer: ObserverSettings
    samples: int
    sample_time_s: float
    timing: Timing
    failure: str | None = field(default=None, metadata=OPTIONAL)
    recording: str | None = field(default=None, metadata=OPTIONAL)

    def to_json(self) -> str:
        """The text of ``summary.json`` (two-space indent, trailing newline)."""
        return json.dumps(self.to_dict(), indent=2) + "\n"


def load_summary(path: str | Path) -> RunSummary:
    """Read and check a ``summary.json``.

    Raises
    ------
    BadInputError
        The file cannot be read, is not JSON, or a field is missing, mistyped or unknown;
        one line naming the file (and the field).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise BadInputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise BadInputError(f"{path}: not valid JSON: {' '.join(str(exc).split())}") from None
    return RunSummary.from_dict(data, source=path)
