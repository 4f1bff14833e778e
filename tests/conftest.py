"""Shared fixtures: the reference robot, its T-S model from the MJCF, and its augmentation.

The robot's numbers are those reconstructed in docs/method.md section 8 (and written in
mjcf/flexible_joint_robot.xml): ``conftest_helpers.REFERENCE`` is the one copy the tests
compare with.
Every fixture here is session-scoped and must not be mutated by a test (the model classes
are frozen dataclasses or treated as read-only).
"""

from __future__ import annotations

import os

# As the CLI does (testbed/cli/__init__.py): OpenBLAS on one thread for the small matrices
# of the tests, set before anything loads numpy.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import mujoco
import pytest

from observer import augmented_model
from testbed.plant import DEFAULT_MJCF
from testbed.robot.parameters import RobotParameters
from testbed.robot.ts_model import robot_ts_model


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
