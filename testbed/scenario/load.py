"""Loading scenario files: every scenario goes through :func:`load_scenario`.

A bad field gives one line that names the file, the field and the problem
(:class:`~testbed.scenario.schema.ScenarioError`).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from pydantic import ValidationError

from testbed.errors import BadInputError
from testbed.scenario.detection import resolve_thresholds
from testbed.scenario.paths import DEFAULT_SCENARIO, SCENARIO_DIR
from testbed.scenario.schema import Scenario, ScenarioError

__all__ = [
    "detection_thresholds",
    "list_scenarios",
    "load_scenario",
    "read_scenario_data",
    "resolve_scenario_path",
    "scenario_from_data",
]


def _format_error(path: Path, exc: ValidationError) -> str:
    errors = exc.errors()
    first = errors[0]
    loc = ".".join(str(p) for p in first["loc"])
    msg = first["msg"].removeprefix("Value error, ")
    more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
    # Cross-field checks run on the whole file (no location): their message names the field.
    return f"{path}: {loc}: {msg}{more}" if loc else f"{path}: {msg}{more}"


def resolve_scenario_path(name_or_path: str | Path | None) -> Path:
    """A path as given, or a bare name looked up in ``scenarios/`` (``paper`` -> paper.toml)."""
    if name_or_path is None:
        return DEFAULT_SCENARIO
    p = Path(name_or_path)
    if p.is_file():
        return p
    candidate = SCENARIO_DIR / (p.name if p.suffix == ".toml" else f"{p.name}.toml")
    if candidate.is_file() and p.parent in (Path("."), Path("scenarios")):
        return candidate
    raise ScenarioError(f"{p}: no such scenario file (`testbed list` names the shipped "
                        "scenarios)")


def load_scenario(name_or_path: str | Path | None = None, **overrides) -> Scenario:
    """Load and validate a scenario.

    Parameters
    ----------
    name_or_path : str or Path, optional
        A file, or a name in ``scenarios/``; default ``scenarios/paper.toml``.
    **overrides
        Top-level sections or fields to replace, e.g. ``observer={"beta": 0.8}`` (merged
        into the section) or ``horizon_s=10``.

    Raises
    ------
    ScenarioError
        One line: file, field, problem.
    """
    path = resolve_scenario_path(name_or_path)
    data = read_scenario_data(path)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    return scenario_from_data(data, path)


def read_scenario_data(path: Path, error: type[BadInputError] = ScenarioError) -> dict:
    """The raw TOML table of a scenario (or sweep) file, not validated (see
    :func:`scenario_from_data`).

    Raises
    ------
    ScenarioError (or ``error``)
        The file cannot be read or is not valid TOML.
    """
    try:
        return tomllib.loads(Path(path).read_text())
    except tomllib.TOMLDecodeError as exc:
        raise error(f"{path}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: cannot read: {exc}") from None


def scenario_from_data(data: dict, path: Path) -> Scenario:
    """Validate a scenario table as if it had been read from ``path``.

    ``path`` anchors the relative MJCF paths and names the file in error messages; a sweep
    uses this to validate each member (its base scenario with fields replaced).

    Raises
    ------
    ScenarioError
        One line: file, field, problem.
    """
    data = dict(data)
    if "path" in data:
        raise ScenarioError(f"{path}: path: reserved key, remove it")
    data["path"] = str(path)
    try:
        scenario = Scenario.model_validate(data)
    except ValidationError as exc:
        raise ScenarioError(_format_error(path, exc)) from None
    if not scenario.mjcf_path().is_file():
        raise ScenarioError(f"{path}: plant.mjcf: no such file {scenario.mjcf_path()}")
    if not scenario.model_mjcf_path().is_file():
        raise ScenarioError(f"{path}: model.mjcf: no such file {scenario.model_mjcf_path()}")
    if scenario.detection is not None:
        detection_thresholds(scenario)  # the thresholds file exists and fits the rule
    return scenario


def detection_thresholds(scenario: Scenario, estimators: list[str] | None = None
                         ) -> tuple[dict[str, dict[str, float]], Path | None]:
    """Every estimator's detection thresholds (per fault) and the calibrated file they come
    from (see :func:`testbed.scenario.detection.resolve_thresholds`).

    Parameters
    ----------
    scenario : Scenario
    estimators : the run's estimator names; default ``"ts"`` and the baselines named by a
        plain name (a ``module:Class`` spec's name is known once it is resolved).

    Raises
    ------
    ScenarioError
        ``[detection]`` is absent, or its thresholds cannot be resolved.
    """
    if scenario.detection is None:
        raise ScenarioError(f"{scenario.path}: detection: the scenario has no [detection]")
    if estimators is None:
        estimators = ["ts", *(b for b in scenario.baselines if ":" not in b)]
    try:
        return resolve_thresholds(scenario.detection, estimators=estimators,
                                  fault_names=scenario.fault_names,
                                  sample_time=scenario.sampling.sample_time_s,
                                  scenario_path=scenario.path or None)
    except BadInputError as exc:
        raise ScenarioError(str(exc)) from None


def list_scenarios() -> list[Path]:
    """Every scenario file in ``scenarios/``, sorted by name."""
    return sorted(SCENARIO_DIR.glob("*.toml"))
