"""The on-disk cache of scipy's answers (observer.numeric_cache, issue 16): a hit is the
array scipy returned, bit for bit, with scipy not even imported; any changed byte misses;
a disabled cache computes and writes nothing; an error is raised and not stored.  Every
test uses a temporary cache directory, never the user's."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
import scipy.linalg
from conftest_helpers import REFERENCE

from observer.cache_store import SynthesisCache
from observer.filters import SteadyStateKalmanFilter
from observer.numeric_cache import cached_expm, cached_solve_discrete_are, numeric_key


@pytest.fixture
def store(tmp_path):
    return SynthesisCache(tmp_path / "cache", enabled=True)


def _entries(store: SynthesisCache) -> list:
    return sorted((store.directory / "numeric").glob("*.npz"))


def test_expm_hit_is_scipys_answer_bit_for_bit(store):
    a = np.array([[0.1, 2.0], [-3.0, 0.05]]) * 0.012
    first = cached_expm(a, store)
    second = cached_expm(a, store)
    assert (store.misses, store.hits) == (1, 1)
    assert len(_entries(store)) == 1
    expected = scipy.linalg.expm(a)
    assert first.dtype == second.dtype == expected.dtype
    assert np.array_equal(first, expected) and np.array_equal(second, expected)


def test_a_changed_byte_or_routine_is_another_entry(store):
    a = np.eye(3) * 0.5
    cached_expm(a, store)
    b = a.copy()
    b[2, 1] = np.nextafter(0.0, 1.0)  # the smallest change a float has
    assert np.array_equal(cached_expm(b, store), scipy.linalg.expm(b))
    assert (store.misses, store.hits) == (2, 0)
    assert numeric_key("x", {"a": a}) != numeric_key("y", {"a": a})
    assert numeric_key("x", {"a": a}) != numeric_key("x", {"a": a.astype(np.float32)})


def test_a_disabled_cache_computes_and_writes_nothing(tmp_path):
    off = SynthesisCache(tmp_path / "cache", enabled=False)
    a = np.diag([0.1, -0.2])
    assert np.array_equal(cached_expm(a, off), scipy.linalg.expm(a))
    assert not (tmp_path / "cache").exists()


def test_dare_hit_is_scipys_answer_and_the_filter_is_the_same(store):
    A = np.array([[1.0, 0.012], [0.0, 0.99]])
    C = np.array([[1.0, 0.0]])
    Q, R = np.diag([1e-6, 1e-4]), np.array([[1e-6]])
    expected = scipy.linalg.solve_discrete_are(A.T, C.T, Q, R)
    for _ in range(2):
        got = cached_solve_discrete_are(A.T, C.T, Q, R, store)
        assert np.array_equal(got, expected)
    assert (store.misses, store.hits) == (1, 1)
    B, D = np.zeros((2, 1)), np.zeros((1, 1))
    plain = SteadyStateKalmanFilter(A, B, C, D, Q, R)
    through = SteadyStateKalmanFilter(A, B, C, D, Q, R, dare_solver=lambda *m:
                                      cached_solve_discrete_are(*m, cache=store))
    assert np.array_equal(plain.P, through.P) and np.array_equal(plain.gain, through.gain)


def test_an_error_is_raised_and_not_stored(store):
    A = np.diag([2.0, 0.5])  # an unstable mode the output does not see: no solution
    C = np.array([[0.0, 1.0]])
    with pytest.raises((ValueError, np.linalg.LinAlgError)):
        cached_solve_discrete_are(A.T, C.T, np.eye(2), np.eye(1), store)
    assert _entries(store) == []


def test_a_warm_cache_builds_the_baselines_without_scipy(tmp_path):
    """The robot's Kalman filter and the EKF's noise: the second process imports no scipy."""
    code = ("import sys\n"
            "import numpy as np\n"
            "from testbed.robot.parameters import RobotParameters\n"
            "from testbed.estimators.noise_rule import RobotFilterSetup\n"
            "from testbed.estimators.kalman import robot_kalman\n"
            "setup = RobotFilterSetup(0.012, ('motor_angle', 'link_angle'), 'link_angle',\n"
            "                         np.full(2, 1e-4), np.zeros(2))\n"
            f"f = robot_kalman(RobotParameters(**{REFERENCE!r}), setup)\n"
            "print(f.P.tobytes().hex(), 'scipy' in sys.modules)\n")
    env = {**os.environ, "TESTBED_CACHE_DIR": str(tmp_path / "cache")}
    env.pop("TESTBED_NO_CACHE", None)
    runs = [subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True, env=env).stdout.split() for _ in range(2)]
    assert runs[0][1] == "True" and runs[1][1] == "False"
    assert runs[0][0] == runs[1][0]
