"""Where the shipped data lie: the folder of ``scenarios/`` and ``mjcf/``.

Imported by the schema (a scenario's default MJCF, the folder of relative paths) and by
the loader; it imports nothing else from the testbed.
"""

from __future__ import annotations

from pathlib import Path

__all__ = [
    "DEFAULT_SCENARIO",
    "REPO_ROOT",
    "ROBOT_MJCF",
    "SCENARIO_DIR",
    "THRESHOLDS_DIR",
]


def _data_root() -> Path:
    """The folder that holds ``scenarios/`` and ``mjcf/``.

    In a checkout (an editable install, or ``PYTHONPATH`` on the repository) that is the
    repository. A wheel (``pip install .``) ships both inside the ``testbed`` package
    (``[tool.setuptools.package-dir]`` in ``pyproject.toml`` maps them there), so for an
    installed copy it is the package's own folder.
    """
    package = Path(__file__).resolve().parents[1]  # testbed/
    return package if (package / "scenarios").is_dir() else package.parent


#: The folder of ``scenarios/`` and ``mjcf/``: the repository in a checkout, the installed
#: ``testbed`` package otherwise. Summaries show paths relative to it.
REPO_ROOT = _data_root()
SCENARIO_DIR = REPO_ROOT / "scenarios"
DEFAULT_SCENARIO = SCENARIO_DIR / "paper.toml"
#: The robot shipped with the testbed: the plant of a scenario that names no ``plant.mjcf``.
ROBOT_MJCF = REPO_ROOT / "mjcf" / "flexible_joint_robot.xml"
#: The calibrated detection thresholds shipped with the testbed (``testbed calibrate`` writes
#: them; ``[detection] thresholds = "<name>"`` reads ``<name>.toml`` from here).
THRESHOLDS_DIR = Path(__file__).resolve().parents[1] / "diagnosis" / "thresholds"
