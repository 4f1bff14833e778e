"""The filters' default settings: a tuned settings file when one is shipped, else the rule.

``testbed/estimators/tuned/<name>.toml`` (written by ``testbed tune``) holds

.. code-block:: toml

    [provenance]              # where the settings came from (all six keys required)
    tune_file = "scenarios/tune/baselines.toml"
    design_set = ["paper", "noisy_sensors"]
    budget = "64 trials x 2 scenarios"
    objective = "slowest settle + steady error"
    best_trial = 41
    date = "2025-01-01"

    [settings]                # keyword settings of the estimator (any subset)
    fa_walk_std = 0.06
    fs_walk_std = 0.01

For ``ekf`` and ``kalman`` these settings are the defaults (a scenario's
``[estimator_settings.<name>]`` overrides them key by key); without the file the defaults
are the untuned noise rule of :mod:`~testbed.estimators.noise_rule`, which stays
available by name as ``ekf_rule`` and ``kalman_rule`` whether or not a file exists.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from testbed.estimators.base import EstimatorError

__all__ = [
    "PROVENANCE_KEYS",
    "TUNED_DIR",
    "source_name",
    "tuned_settings",
]

#: Where the shipped tuned settings files lie (one ``<name>.toml`` per estimator).
TUNED_DIR = Path(__file__).resolve().parent / "tuned"
#: The testbed package's directory: a file inside it is named relative to its parent.
PACKAGE_DIR = Path(__file__).resolve().parents[1]
#: The keys a tuned file's ``[provenance]`` table must have.
PROVENANCE_KEYS = ("tune_file", "design_set", "budget", "objective", "best_trial", "date")


def tuned_settings(name: str, directory: Path | None = None
                   ) -> tuple[dict, dict | None, Path | None]:
    """The settings, provenance and path of ``<directory>/<name>.toml``.

    Parameters
    ----------
    name : str
        The estimator's name (``"ekf"``, ``"kalman"``).
    directory : Path, optional
        Default :data:`TUNED_DIR`.

    Returns
    -------
    settings, provenance, path
        ``({}, None, None)`` when there is no such file (the rule applies).

    Raises
    ------
    EstimatorError
        The file is not valid TOML, lacks ``[provenance]`` or one of its keys, or its
        ``[settings]`` is not a table (one line naming the file and the field).
    """
    path = (TUNED_DIR if directory is None else Path(directory)) / f"{name}.toml"
    if not path.is_file():
        return {}, None, None
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, OSError, UnicodeDecodeError) as exc:
        raise EstimatorError(f"{path}: not a readable TOML file: {exc}") from None
    unknown = sorted(set(data) - {"provenance", "settings"})
    if unknown:
        raise EstimatorError(f"{path}: {unknown[0]}: unknown table (expected [provenance] "
                             "and [settings])")
    provenance = data.get("provenance")
    if not isinstance(provenance, dict):
        raise EstimatorError(f"{path}: provenance: a tuned settings file needs a "
                             "[provenance] table")
    missing = [k for k in PROVENANCE_KEYS if k not in provenance]
    if missing:
        raise EstimatorError(f"{path}: provenance.{missing[0]}: missing")
    settings = data.get("settings", {})
    if not isinstance(settings, dict):
        raise EstimatorError(f"{path}: settings: expected a table")
    return dict(settings), dict(provenance), path


def source_name(path: Path) -> str:
    """``path`` as a summary names it: a file inside the testbed package relative to the
    package's parent (``testbed/estimators/tuned/ekf.toml``, the same in every checkout and
    installation), any other file as it was given."""
    resolved = Path(path).resolve()
    if resolved.is_relative_to(PACKAGE_DIR):
        return resolved.relative_to(PACKAGE_DIR.parent).as_posix()
    return str(path)
