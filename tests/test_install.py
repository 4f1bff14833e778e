"""What ``pyproject.toml`` promises is true: the Python it needs, the files a wheel ships.

A plain ``pip install .`` (no ``-e``) must give a ``testbed`` that runs from any folder:
the scenarios and the robot ship inside the package. The slow test builds the wheel,
unpacks it as pip would into site-packages, and runs the CLI from outside the repository.
"""

from __future__ import annotations

import fnmatch
import importlib.metadata
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest
from conftest_helpers import REPO
from packaging.requirements import Requirement
from packaging.specifiers import SpecifierSet
from packaging.version import Version

PYPROJECT = tomllib.loads((REPO / "pyproject.toml").read_text())
# Guards against a hung build or run, not timing assertions.
BUILD_TIMEOUT_S = 600
RUN_TIMEOUT_S = 300


def _python_floor(spec: str) -> Version:
    """The lowest Python a ``>=X.Y`` specifier admits (the only form used here)."""
    floors = [Version(s.version) for s in SpecifierSet(spec) if s.operator == ">="]
    assert len(floors) == 1, f"expected one '>=' in {spec!r}"
    return floors[0]


FLOOR = _python_floor(PYPROJECT["project"]["requires-python"])


def test_this_interpreter_is_admitted():
    assert SpecifierSet(PYPROJECT["project"]["requires-python"]).contains(
        ".".join(map(str, sys.version_info[:3])))


def test_the_floor_is_at_least_what_the_installed_dependencies_require():
    # Each core dependency as installed here states its own Requires-Python; promising
    # an older Python than any of them would be untrue (rerun-sdk 0.41, mujoco 4,
    # cvxpy 1.9, numpy 2.4 all state >= 3.11).
    for text in PYPROJECT["project"]["dependencies"]:
        name = Requirement(text).name
        required = importlib.metadata.metadata(name).get("Requires-Python")
        if required:
            floors = [Version(s.version) for s in SpecifierSet(required)
                      if s.operator in (">=", ">")]
            assert all(FLOOR >= f for f in floors), f"{name} requires Python {required}"


def test_the_floor_admits_tomllib():
    # tomllib entered the standard library in Python 3.11 (PEP 680).
    users = [p for p in (*REPO.glob("observer/**/*.py"), *REPO.glob("testbed/**/*.py"))
             if re.search(r"^import tomllib", p.read_text(), re.M)]
    assert users, "no module imports tomllib: this test is stale"
    assert Version("3.11") <= FLOOR


def test_ruff_targets_the_floor():
    assert PYPROJECT["tool"]["ruff"]["target-version"] == f"py3{FLOOR.minor}"


def _setuptools() -> dict:
    return PYPROJECT["tool"]["setuptools"]


def _source_dir(package: str) -> Path:
    """Where a listed package's files lie in the checkout (``package-dir`` mapping)."""
    mapping = _setuptools().get("package-dir", {})
    parts = package.split(".")
    for k in range(len(parts), 0, -1):
        head = ".".join(parts[:k])
        if head in mapping:
            return REPO / mapping[head] / Path(*parts[k:])
    return REPO / Path(*parts)


def test_every_python_package_is_listed():
    listed = set(_setuptools()["packages"])
    for top in ("observer", "testbed"):
        for init in (REPO / top).rglob("__init__.py"):
            name = ".".join(init.parent.relative_to(REPO).parts)
            assert name in listed, f"{name} is missing from [tool.setuptools].packages"


def test_every_data_file_is_shipped():
    # Every file of a mapped folder (scenarios/, mjcf/) matches a package-data pattern of
    # the package it lands in; else a wheel would silently lack it.
    data = _setuptools()["package-data"]
    for package in _setuptools()["package-dir"]:
        root = _source_dir(package)
        assert root.is_dir(), root
        for path in root.rglob("*"):
            if path.is_dir() or "__pycache__" in path.parts:
                continue
            owner = ".".join([package, *path.parent.relative_to(root).parts])
            patterns = data.get(owner, [])
            assert owner in _setuptools()["packages"], f"{owner} is not a listed package"
            assert any(fnmatch.fnmatch(path.name, pat) for pat in patterns), \
                f"{path.relative_to(REPO)} matches no package-data pattern of {owner}"


@pytest.fixture(scope="module")
def unpacked_wheel(tmp_path_factory) -> Path:
    """The wheel of this checkout, built by pip and unpacked as into site-packages."""
    out = tmp_path_factory.mktemp("wheel")
    # Built from a copy: setuptools leaves build/ behind, and a stale build/lib in the
    # checkout would leak into later wheels.
    source = out / "source"
    shutil.copytree(REPO, source, ignore=shutil.ignore_patterns(
        ".git", ".venv", "runs", "build", "*.egg-info", "__pycache__", ".*_cache"))
    proc = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", str(source), "--no-deps", "-q", "-w", str(out)],
        capture_output=True, text=True, timeout=BUILD_TIMEOUT_S, check=False)
    assert proc.returncode == 0, proc.stderr
    (wheel,) = out.glob("*.whl")
    site = out / "site-packages"
    with zipfile.ZipFile(wheel) as archive:
        archive.extractall(site)
    return site


def _run_installed(site: Path, cwd: Path, *args: str) -> subprocess.CompletedProcess:
    # Only the unpacked wheel on the path, started outside the repository, so nothing
    # can be found relative to the source tree.
    env = {**os.environ, "PYTHONPATH": str(site)}
    return subprocess.run([sys.executable, *args], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=RUN_TIMEOUT_S, check=False)


def test_an_installed_wheel_runs_a_scenario_from_anywhere(unpacked_wheel, tmp_path):
    where = _run_installed(unpacked_wheel, tmp_path, "-c",
                           "import testbed.scenario as s; print(s.__file__); print(s.REPO_ROOT)")
    module_file, data_root = where.stdout.split()
    assert Path(module_file).is_relative_to(unpacked_wheel), "imported the checkout"
    assert Path(data_root) == unpacked_wheel / "testbed"
    # A scenario file outside scenarios/ that names no MJCF gets the shipped robot.
    (tmp_path / "mine.toml").write_text('name = "mine"\nhorizon_s = 3.0\n')
    proc = _run_installed(unpacked_wheel, tmp_path, "-m", "testbed", "run", "mine.toml",
                          "--quiet", "--no-rrd", "--out", str(tmp_path / "o"))
    assert proc.returncode == 0, proc.stderr  # no fault, default bounds: it passes
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert summary["plant"]["mjcf"] == "mjcf/flexible_joint_robot.xml"
    listing = _run_installed(unpacked_wheel, tmp_path, "-m", "testbed", "list")
    assert listing.returncode == 0 and "paper" in listing.stdout
    assert not (tmp_path / "runs").exists()


def test_a_scenario_that_names_no_mjcf_gets_the_robot_wherever_it_lies(tmp_path):
    from testbed.scenario import ROBOT_MJCF, load_scenario

    (tmp_path / "mine.toml").write_text('name = "mine"\n')
    scenario = load_scenario(tmp_path / "mine.toml")
    assert scenario.mjcf_path() == ROBOT_MJCF.resolve() == scenario.model_mjcf_path()
    assert ROBOT_MJCF.is_file()


def test_an_explicit_mjcf_stays_relative_to_the_scenario_file(tmp_path):
    from testbed.scenario import ROBOT_MJCF, load_scenario

    (tmp_path / "robots").mkdir()
    shutil.copy(ROBOT_MJCF, tmp_path / "robots" / "copy.xml")
    (tmp_path / "sub").mkdir()
    relative = '"../robots/copy.xml"'
    (tmp_path / "sub" / "mine.toml").write_text(
        f'name = "mine"\n[plant]\nmjcf = {relative}\n[model]\nmjcf = {relative}\n')
    scenario = load_scenario(tmp_path / "sub" / "mine.toml")
    assert scenario.mjcf_path() == (tmp_path / "robots" / "copy.xml").resolve()
    assert scenario.model_mjcf_path() == scenario.mjcf_path()
