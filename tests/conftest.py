"""Shared fixtures: the reference robot, its T-S model from the MJCF, and its augmentation.

The robot's numbers are those reconstructed in docs/method.md section 8 (and written in
mjcf/flexible_joint_robot.xml): ``conftest_helpers.REFERENCE`` is the one copy the tests
compare with.
Every fixture here is session-scoped and must not be mutated by a test (the model classes
are frozen dataclasses or treated as read-only).

The synthesis cache (observer.cache) of the whole session, and of the processes its tests
start, is a temporary directory, never the user's: ``TESTBED_CACHE_DIR`` is set before
any test runs and the directory removed at the end (one directory for all the
pytest-xdist workers of a session).
"""

from __future__ import annotations

import os
import shutil
import tempfile

# As the CLI does (testbed/cli/__init__.py): OpenBLAS on one thread for the small matrices
# of the tests, set before anything loads numpy.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import mujoco
import pytest

from observer import augmented_model
from testbed.plant import DEFAULT_MJCF
from testbed.robot.parameters import RobotParameters
from testbed.robot.ts_model import robot_ts_model

# Under pytest-xdist the workers share the controller's directory (it is made before they
# start and they inherit the variable): a design solved by one worker is read by the other.
_WORKER = os.environ.get("PYTEST_XDIST_WORKER")
_SESSION_CACHE = os.environ.get("TS_OBSERVER_TEST_SESSION_CACHE") if _WORKER else None
if _SESSION_CACHE is None:
    _SESSION_CACHE = tempfile.mkdtemp(prefix="ts-observer-test-cache-")
    os.environ["TS_OBSERVER_TEST_SESSION_CACHE"] = _SESSION_CACHE
os.environ["TESTBED_CACHE_DIR"] = _SESSION_CACHE
os.environ.pop("TESTBED_NO_CACHE", None)


def pytest_unconfigure(config):
    """Remove the session's cache directory (the process that made it)."""
    if not _WORKER:
        shutil.rmtree(_SESSION_CACHE, ignore_errors=True)


@pytest.fixture(scope="session")
def robot_parameters() -> RobotParameters:
    """The robot as read from the compiled mjcf/flexible_joint_robot.xml."""
    return RobotParameters.from_mujoco(mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF)))


@pytest.fixture(scope="session")
def robot_model(robot_parameters):
    """The Euler T-S descriptor model (eq. 43) built from the MJCF, default outputs."""
    return robot_ts_model(robot_parameters)


@pytest.fixture(scope="session")
def robot_aug(robot_model):
    """``(model, augmented model)`` of the robot (eq. 16)."""
    return robot_model, augmented_model(robot_model)
