"""Sweep files (``scenarios/sweeps/*.toml``): a base scenario and what varies, as members.

A sweep file names a base scenario and the fields that vary, by dotted path into the
scenario's table (``plant.perturb.scale.link_mass``, ``faults.0.magnitude``,
``sampling.sensors.link_angle.noise_std``, ``observer.beta``, ``seed``, ...)::

    scenario = "paper"        # a name in scenarios/ or a path relative to this file
    repetitions = 3           # optional: each member with seeds seed, seed+1, seed+2
    [set]                     # optional: fields fixed for every member
    horizon_s = 20.0
    [vary]                    # a grid: every combination of these lists
    "plant.perturb.scale.link_mass" = [0.9, 1.0, 1.1]
    "observer.beta" = [0.9, 0.95]
    [sample]                  # optional: seeded random members
    members = 50
    seed = 0
    "faults.0.magnitude" = { low = 0.1, high = 0.5 }            # uniform
    "sampling.sensors.link_angle.noise_std" = { low = 1e-5, high = 1e-3, log = true }
    "observer.method" = { choices = ["decay", "l2"] }

The members are the grid's points (last ``[vary]`` key fastest) times the ``[sample]``
draws (the same draws at every grid point, so grid points are compared on the same
samples) times the repetitions. Every member is validated by the scenario schema before
anything runs; any problem is a :class:`~testbed.errors.SweepError` (one line naming
the sweep file, the field and, where it is a member's value, the member).

A member's key is a hash of its whole validated scenario and of the MJCF files it reads:
the same member in another sweep, or after an interrupted run, has the same key; members
with the same key (a choice drawn twice) are run once and share the result.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args, get_origin

import numpy as np
from pydantic import BaseModel

from testbed.errors import BadInputError, SweepError
from testbed.scenario import (
    Scenario,
    read_scenario_data,
    resolve_scenario_path,
    scenario_from_data,
)

__all__ = ["Member", "Sweep", "load_sweep", "member_key", "set_dotted"]

#: Keys of ``[sample]`` that configure the draw; every other key is a dotted path.
SAMPLE_SETTINGS = ("members", "seed")
TOP_LEVEL_KEYS = ("scenario", "description", "repetitions", "set", "vary", "sample")


@dataclass(frozen=True)
class Member:
    """One run of a sweep: its position, what it changes, and its validated scenario."""

    index: int
    values: dict[str, Any]  # dotted path -> value, in column order
    scenario: Scenario
    key: str

    def label(self) -> str:
        """``path=value, ...`` (for messages)."""
        return _label(self.values)


def _label(values: dict[str, Any]) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in values.items()) or "the base scenario"


@dataclass(frozen=True)
class Sweep:
    """A loaded, fully validated sweep."""

    path: Path
    name: str
    description: str
    base_path: Path
    varied: tuple[str, ...]  # the columns of the varied values, in member order
    members: tuple[Member, ...]


# ------------------------------------------------------------------------- dotted paths
def _strip(tp):
    """The type under ``Annotated`` and ``Optional`` (the first non-None alternative)."""
    while True:
        origin = get_origin(tp)
        if origin is typing.Annotated:
            tp = get_args(tp)[0]
        elif origin in (typing.Union, types.UnionType):
            options = [a for a in get_args(tp) if a is not type(None)]
            tp = options[0]
        else:
            return tp


def check_path(path: str) -> None:
    """Raise ``ValueError`` unless ``path`` names a field of the scenario schema.

    Walks :class:`~testbed.scenario.Scenario`'s fields: a model takes a field name, a
    list an index, a dict a key (one of its names when the keys are a fixed set).
    """
    tp: Any = Scenario
    parts = path.split(".")
    for i, part in enumerate(parts):
        where = ".".join(parts[:i]) or "the scenario"
        tp = _strip(tp)
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            if part not in tp.model_fields or part == "path":
                raise ValueError(f"unknown field: {where} has no field {part!r}")
            tp = tp.model_fields[part].annotation
        elif get_origin(tp) is list:
            if not part.isdigit():
                raise ValueError(f"{where} is a list: {part!r} must be an index")
            tp = get_args(tp)[0]
        elif get_origin(tp) is dict:
            key_tp, tp = (_strip(a) for a in get_args(tp))
            if get_origin(key_tp) is Literal and part not in get_args(key_tp):
                raise ValueError(f"unknown field: {where} has no entry {part!r} (one of "
                                 f"{', '.join(get_args(key_tp))})")
        else:
            raise ValueError(f"unknown field: {where} is a value, it has no field {part!r}")


def set_dotted(data: dict, path: str, value: Any) -> None:
    """Replace the field at ``path`` in a raw scenario table, creating tables on the way.

    A list (``faults``) is indexed by number and must already hold that entry.
    """
    parts = path.split(".")
    node: Any = data
    for depth, part in enumerate(parts):
        last = depth == len(parts) - 1
        if isinstance(node, list):
            idx = int(part)
            if idx >= len(node):
                raise ValueError(f"{'.'.join(parts[:depth])}: the base scenario has "
                                 f"{len(node)} entries, no index {idx}")
            if last:
                node[idx] = value
            node = node[idx]
        elif last:
            node[part] = value
        else:
            if part not in node:
                node[part] = [] if parts[depth + 1].isdigit() else {}
            node = node[part]


# ---------------------------------------------------------------------------- the file
def _base_scenario_path(path: Path, name: Any) -> Path:
    if not isinstance(name, str) or not name:
        raise SweepError(f"{path}: scenario: needs a scenario name or a path")
    relative = path.parent / name
    if relative.is_file():
        return relative.resolve()
    try:
        return resolve_scenario_path(name).resolve()
    except BadInputError:
        raise SweepError(f"{path}: scenario: no scenario {name!r} in scenarios/ nor "
                         f"file {relative}") from None


def _check_table(path: Path, raw: dict, section: str) -> dict:
    table = raw.get(section, {})
    if not isinstance(table, dict):
        raise SweepError(f"{path}: {section}: must be a table")
    for key in table:
        if section == "sample" and key in SAMPLE_SETTINGS:
            continue
        try:
            check_path(key)
        except ValueError as exc:
            raise SweepError(f"{path}: {section}.{key}: {exc}") from None
    return table


def _grid(path: Path, vary: dict) -> list[dict]:
    for key, values in vary.items():
        if not isinstance(values, list):
            raise SweepError(f"{path}: vary.{key}: must be a list of values")
        if not values:
            raise SweepError(f"{path}: vary.{key}: empty list, nothing to run")
    keys = list(vary)
    return [dict(zip(keys, combo, strict=True))
            for combo in itertools.product(*(vary[k] for k in keys))]


def _positive_int(path: Path, field: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        what = "zero samples" if field == "sample.members" and value == 0 else "invalid"
        raise SweepError(f"{path}: {field}: {what}: needs a whole number >= {minimum}, "
                         f"got {value!r}")
    return value


def _draw_one(path: Path, key: str, spec: Any, rng: np.random.Generator) -> Any:
    field = f"{path}: sample.{key}"
    if not isinstance(spec, dict):
        raise SweepError(f"{field}: needs {{ low = .., high = .. }} or {{ choices = [..] }}")
    if set(spec) == {"choices"}:
        if not isinstance(spec["choices"], list) or not spec["choices"]:
            raise SweepError(f"{field}: choices: empty, nothing to draw from")
        return spec["choices"][int(rng.integers(len(spec["choices"])))]
    if not {"low", "high"} <= set(spec) <= {"low", "high", "log"}:
        raise SweepError(f"{field}: needs exactly low and high (and optionally log)")
    low, high, log = spec["low"], spec["high"], spec.get("log", False)
    if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (low, high)):
        raise SweepError(f"{field}: low and high must be numbers")
    if not high > low:
        raise SweepError(f"{field}: empty range: low ({low}) must be below high ({high})")
    if log:
        if low <= 0:
            raise SweepError(f"{field}: log = true needs low > 0")
        return float(np.exp(rng.uniform(np.log(low), np.log(high))))
    return float(rng.uniform(low, high))


def _samples(path: Path, sample: dict) -> list[dict]:
    """The ``[sample]`` draws: one generator seeded by ``sample.seed``, keys in file order."""
    if not sample:
        return [{}]
    if "members" not in sample:
        raise SweepError(f"{path}: sample.members: missing (how many members to draw)")
    n = _positive_int(path, "sample.members", sample["members"], 1)
    seed = _positive_int(path, "sample.seed", sample.get("seed", 0), 0)
    ranges = {k: v for k, v in sample.items() if k not in SAMPLE_SETTINGS}
    if not ranges:
        raise SweepError(f"{path}: sample: no field to sample (add e.g. "
                         '"observer.beta" = { low = 0.85, high = 0.95 })')
    rng = np.random.default_rng(seed)
    return [{k: _draw_one(path, k, spec, rng) for k, spec in ranges.items()} for _ in range(n)]


def _check_overlaps(path: Path, raw: dict, repetitions: int) -> None:
    sections = {s: set(raw.get(s, {})) - (set(SAMPLE_SETTINGS) if s == "sample" else set())
                for s in ("set", "vary", "sample")}
    for a, b in itertools.combinations(sections, 2):
        both = sorted(sections[a] & sections[b])
        if both:
            raise SweepError(f"{path}: {b}.{both[0]}: also in [{a}]; give a field in one place")
    if repetitions > 1 and any("seed" in keys for keys in sections.values()):
        raise SweepError(f"{path}: repetitions: the seed is also set or varied; "
                         "use one or the other")


def load_sweep(path: str | Path, *, raw: dict | None = None,
               base_drop: tuple[str, ...] = ()) -> Sweep:
    """Read a sweep file and validate every member (no simulation).

    Parameters
    ----------
    path : the sweep file.
    raw : dict, optional
        Its table already read (a file that embeds a sweep, e.g. ``testbed calibrate``'s,
        minus its own sections); default: read ``path``.
    base_drop : top-level keys removed from the base scenario before the members are made.

    Raises
    ------
    SweepError
        One line naming the sweep file, the field and, for a value the scenario schema
        rejects, the member.
    """
    path = Path(path)
    raw = read_scenario_data(path, SweepError) if raw is None else raw
    unknown = sorted(set(raw) - set(TOP_LEVEL_KEYS))
    if unknown:
        raise SweepError(f"{path}: {unknown[0]}: unknown key (known: "
                         f"{', '.join(TOP_LEVEL_KEYS)})")
    base_path = _base_scenario_path(path, raw.get("scenario"))
    fixed = _check_table(path, raw, "set")
    grid = _grid(path, _check_table(path, raw, "vary"))
    samples = _samples(path, _check_table(path, raw, "sample"))
    repetitions = _positive_int(path, "repetitions", raw.get("repetitions", 1), 1)
    _check_overlaps(path, raw, repetitions)
    base = read_scenario_data(base_path)
    for key in base_drop:
        base.pop(key, None)
    for key, value in fixed.items():
        _apply(path, base, f"set.{key}", key, value)
    base_seed = base.get("seed", 0)
    combos = [{**g, **s, **({"seed": base_seed + r} if repetitions > 1 else {})}
              for g, s, r in itertools.product(grid, samples, range(repetitions))]
    members = _validate_members(path, base_path, base, combos, raw)
    return Sweep(path=path, name=path.stem, description=str(raw.get("description", "")),
                 base_path=base_path, varied=tuple(combos[0]), members=tuple(members))


def _apply(path: Path, data: dict, field: str, key: str, value: Any) -> None:
    try:
        set_dotted(data, key, value)
    except (ValueError, TypeError) as exc:
        raise SweepError(f"{path}: {field}: {exc}") from None


def _section_of(raw: dict, key: str) -> str:
    for section in ("vary", "sample", "set"):
        if key in raw.get(section, {}):
            return section
    return "repetitions"


def _validate_members(path: Path, base_path: Path, base: dict, combos: list[dict],
                      raw: dict) -> list[Member]:
    members = []
    for index, values in enumerate(combos):
        data = copy.deepcopy(base)
        for key, value in values.items():
            _apply(path, data, f"{_section_of(raw, key)}.{key}", key, value)
        label = _label(values)
        try:
            scenario = scenario_from_data(data, base_path)
        except BadInputError as exc:
            reason = str(exc).removeprefix(f"{base_path}: ")
            loc = reason.split(":")[0]
            field = next((f"{_section_of(raw, k)}.{k}" for k in [*values, *raw.get("set", {})]
                          if k.startswith(loc) or loc.startswith(k)), "member")
            raise SweepError(f"{path}: {field}: member {index} ({label}): {reason}") from None
        members.append(Member(index=index, values=values, scenario=scenario,
                              key=member_key(scenario)))
    return members


def _file_digest(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def member_key(scenario: Scenario) -> str:
    """A hash of the whole validated scenario and of the MJCF files it reads (16 hex digits).

    The scenario file's own path is left out (the member is what it contains), the MJCF
    files' contents are in: editing the robot invalidates the rows computed on it.
    """
    content = {
        "scenario": scenario.model_dump(mode="json", exclude={"path"}),
        "plant_mjcf": _file_digest(scenario.mjcf_path()),
        "model_mjcf": _file_digest(scenario.model_mjcf_path()),
    }
    text = json.dumps(content, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]
