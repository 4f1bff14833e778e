"""Tune files (``scenarios/tune/*.toml``): which estimators, on which design set, by what.

A tune file names the estimators to tune, the DESIGN SET they are tuned on (a sweep file,
``scenarios/benchmark/design.toml``), optionally the held-out TEST SET (refused if it shares
a member with the design set), the objective's weights, the number of trials and the
sampler's seed::

    description = "..."
    design = "../benchmark/design.toml"     # a sweep file, relative to this file
    test = "../benchmark/test.toml"         # optional: the held-out set, checked disjoint
    estimators = ["ekf", "kalman", "ts"]    # registry specs (names, module:Class, file.py:Class)
    trials = 40                             # per estimator: every one gets the same budget
    seed = 0                                # the TPE sampler's seed
    [objective]                             # optional: testbed.tune.objective.Objective
    settle = 1.0
    steady = 20.0
    [space.ts]                              # optional: narrow (or fix) an estimator's tunables
    method = { choices = ["decay", "noise"] }
    beta = { low = 0.85, high = 0.99 }

Every problem is a :class:`~testbed.errors.TuneError` (exit 2): one line naming the tune
file and the field, raised before anything runs or is written.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

from testbed.errors import BadInputError, TuneError
from testbed.scenario import Scenario, read_scenario_data
from testbed.sweep.spec import Sweep, load_sweep
from testbed.tune.objective import Objective
from testbed.tune.space import Space, search_space

__all__ = ["TOP_LEVEL_KEYS", "TuneSpec", "load_tune", "member_identity", "shared_members"]

TOP_LEVEL_KEYS = ("description", "design", "test", "estimators", "trials", "seed",
                  "objective", "space")
#: Scenario fields that name or describe a member, not what it simulates.
_LABEL_FIELDS = {"path", "name", "description", "expect", "expect_reason"}


@dataclass(frozen=True)
class TuneSpec:
    """A loaded, validated tune file (the estimators resolved, the sets expanded)."""

    path: Path
    name: str
    description: str
    design: Sweep
    test: Sweep | None
    estimators: tuple[str, ...]  # the specs as written (resolved relative to the file)
    trials: int
    seed: int
    objective: Objective
    space: dict[str, dict[str, Any]] = field(default_factory=dict)

    def fingerprint(self) -> str:
        """A hash of what the tune's trials depend on (estimators, design members,
        objective, space, seed): a resumed tune must have the same."""
        content = {"estimators": self.estimators, "seed": self.seed,
                   "design": [m.key for m in self.design.members],
                   "objective": self.objective.as_dict(), "space": self.space}
        text = json.dumps(content, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def spaces(self) -> list[Space]:
        """Each estimator's search space, in the tune file's order."""
        return [search_space(self.path, e, self.space.get(e, {})) for e in self.estimators]


def member_identity(scenario: Scenario) -> str:
    """What a member simulates, as canonical JSON: the validated scenario without the
    fields that only name it (``name``, ``description``, ``expect``, ...)."""
    data = scenario.model_dump(mode="json", exclude=_LABEL_FIELDS)
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def shared_members(design: Sweep, test: Sweep) -> list[tuple[int, int]]:
    """``(design index, test index)`` of every pair of members that simulate the same
    thing (:func:`member_identity`); empty when the test set is held out."""
    test_ids: dict[str, int] = {}
    for m in test.members:
        test_ids.setdefault(member_identity(m.scenario), m.index)
    return [(m.index, test_ids[i]) for m in design.members
            if (i := member_identity(m.scenario)) in test_ids]


def _set_file(path: Path, raw: dict, key: str) -> Sweep:
    value = raw[key]
    if not isinstance(value, str) or not value:
        raise TuneError(f"{path}: {key}: needs the path of a sweep file")
    target = (path.parent / value)
    if not target.is_file():
        raise TuneError(f"{path}: {key}: no sweep file {target}")
    try:
        return load_sweep(target)
    except BadInputError as exc:
        raise TuneError(f"{path}: {key}: {' '.join(str(exc).split())}") from None


def _whole(path: Path, key: str, value: Any, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise TuneError(f"{path}: {key}: needs a whole number >= {minimum}, got {value!r}")
    return value


def _estimators(path: Path, value: Any) -> tuple[str, ...]:
    if not isinstance(value, list) or not value:
        raise TuneError(f"{path}: estimators: needs a non-empty list of estimator names")
    if not all(isinstance(v, str) and v for v in value):
        raise TuneError(f"{path}: estimators: every entry must be a name or spec string")
    if len(set(value)) != len(value):
        raise TuneError(f"{path}: estimators: an estimator is named twice")
    return tuple(value)


def _objective(path: Path, raw: Any) -> Objective:
    if not isinstance(raw, dict):
        raise TuneError(f"{path}: objective: must be a table")
    known = {f.name for f in fields(Objective)}
    for key in raw:
        if key not in known:
            raise TuneError(f"{path}: objective.{key}: unknown field (known: "
                            f"{', '.join(sorted(known))})")
    try:
        return Objective.from_table(raw)
    except ValueError as exc:
        raise TuneError(f"{path}: objective.{exc}") from None


def load_tune(path: str | Path) -> TuneSpec:
    """Read and validate a tune file: the sets expanded, the estimators and their spaces
    checked (:func:`testbed.tune.space.search_space`); nothing runs.

    Raises
    ------
    TuneError
        One line naming the tune file and the field.
    """
    path = Path(path)
    raw = read_scenario_data(path, TuneError)
    unknown = sorted(set(raw) - set(TOP_LEVEL_KEYS))
    if unknown:
        raise TuneError(f"{path}: {unknown[0]}: unknown field (known: "
                        f"{', '.join(TOP_LEVEL_KEYS)})")
    for key in ("design", "estimators", "trials"):
        if key not in raw:
            raise TuneError(f"{path}: {key}: missing")
    estimators = _estimators(path, raw["estimators"])
    trials = _whole(path, "trials", raw["trials"], 1)
    seed = _whole(path, "seed", raw.get("seed", 0), 0)
    objective = _objective(path, raw.get("objective", {}))
    space = raw.get("space", {})
    if not isinstance(space, dict) or not all(isinstance(v, dict) for v in space.values()):
        raise TuneError(f"{path}: space: must be a table of tables ([space.<estimator>])")
    design = _set_file(path, raw, "design")
    if not design.members:
        raise TuneError(f"{path}: design: the design set has no member")
    test = _set_file(path, raw, "test") if "test" in raw else None
    if test is not None and (shared := shared_members(design, test)):
        d, t = shared[0]
        raise TuneError(f"{path}: design: member {d} of {design.path} is member {t} of the "
                        f"test set {test.path}: the test set must be held out")
    spec = TuneSpec(path=path, name=path.stem, description=str(raw.get("description", "")),
                    design=design, test=test, estimators=estimators, trials=trials,
                    seed=seed, objective=objective, space=space)
    for est in estimators:
        search_space(path, est, space.get(est, {}))  # resolved, [space.<est>] checked
    for name in space:
        if name not in estimators:
            raise TuneError(f"{path}: space.{name}: not one of the tune's estimators")
    return spec
