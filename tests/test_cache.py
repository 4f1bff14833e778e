"""The on-disk cache of syntheses and certificates (observer.cache, issue 16): a hit is the
stored answer array for array, any changed byte or setting misses, a corrupt entry is a
miss that is rewritten, concurrent writers leave a whole entry, TESTBED_NO_CACHE bypasses
it.  Every test uses a temporary cache directory, never the user's."""

from __future__ import annotations

import dataclasses
import multiprocessing
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from model_factory import random_model

import observer.synthesis as synthesis
import observer.synthesis_solve as synthesis_solve
from observer import augmented_model
from observer.cache import (
    SynthesisCache,
    cache_directory,
    cached_certified_decay,
    cached_synthesize,
    encode,
)


@pytest.fixture(autouse=True)
def tmp_cache(tmp_path, monkeypatch):
    """Every test's default cache is a fresh temporary directory."""
    monkeypatch.setenv("TESTBED_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.delenv("TESTBED_NO_CACHE", raising=False)
    return tmp_path / "cache"


@pytest.fixture(scope="module")
def aug():
    return augmented_model(random_model(2, q=2))


@pytest.fixture
def solves(monkeypatch):
    """Counts the solver calls of the synthesis (and of the certificates)."""
    calls = []
    solve = synthesis_solve.run_solver

    def counted(problem, solver, options=None):
        calls.append(solver)
        return solve(problem, solver, options)

    monkeypatch.setattr(synthesis_solve, "run_solver", counted)
    return calls


def assert_identical(a, b):
    assert type(a) is type(b)
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            assert isinstance(y, np.ndarray) and x.dtype == y.dtype and np.array_equal(x, y)
        elif isinstance(x, dict):
            assert x.keys() == y.keys()
            assert all(np.array_equal(x[k], y[k]) and x[k].dtype == y[k].dtype for k in x)
        else:
            assert x == y, f.name


@pytest.mark.parametrize("method", ["decay", "noise"])
def test_hit_returns_the_stored_result_without_a_solve(aug, solves, method):
    first = cached_synthesize(aug, method, 0.9)
    assert first.feasible and solves
    solves.clear()
    cache = SynthesisCache()
    second = cached_synthesize(aug, method, 0.9, cache=cache)
    assert not solves and cache.hits == 1 and cache.misses == 0
    assert_identical(first, second)


def test_infeasible_answer_is_cached_too(solves):
    aug = augmented_model(random_model(0, q=3))
    first = cached_synthesize(aug, "paper", 0.5)
    second = cached_synthesize(aug, "paper", 0.5)
    assert not first.feasible and first.reason
    assert_identical(first, second)


def test_a_changed_matrix_byte_or_setting_misses(aug, solves):
    cached_synthesize(aug, "decay", 0.9)
    n = len(solves)
    Qt = aug.Qt.copy()
    Qt.view(np.uint8)[0] ^= 1  # one bit of one entry
    other = dataclasses.replace(aug, Qt=Qt)
    for args, kwargs in [((other, "decay", 0.9), {}), ((aug, "decay", 0.91), {}),
                         ((aug, "decay", 0.9), {"margin": 2e-4}),
                         ((aug, "decay", 0.9), {"relaxation": "tanaka-wang"}),
                         ((aug, "noise", 0.9), {}), ((aug, "decay", 0.9), {"solver": "SCS"})]:
        cache = SynthesisCache()
        cached_synthesize(*args, cache=cache, **kwargs)
        assert cache.misses == 1 and cache.hits == 0, (args[1:], kwargs)
        assert len(solves) > n
        n = len(solves)


def test_corrupt_entry_is_a_miss_and_is_rewritten(aug, tmp_cache):
    first = cached_synthesize(aug, "decay", 0.9)
    (path,) = (tmp_cache / "synthesis").glob("*.npz")
    for garbage in (b"", b"not a zip file", path.read_bytes()[:100]):
        path.write_bytes(garbage)
        cache = SynthesisCache()
        again = cached_synthesize(aug, "decay", 0.9, cache=cache)
        assert cache.misses == 1 and cache.hits == 0
        assert again.feasible and np.array_equal(again.gains, first.gains)
        cache = SynthesisCache()
        cached_synthesize(aug, "decay", 0.9, cache=cache)
        assert cache.hits == 1  # rewritten whole


def test_entry_of_another_key_is_a_miss(aug, tmp_cache):
    cached_synthesize(aug, "decay", 0.9)
    cached_synthesize(aug, "decay", 0.8)
    a, b = sorted((tmp_cache / "synthesis").glob("*.npz"))
    a.write_bytes(b.read_bytes())  # a's file now holds b's entry
    cache = SynthesisCache()
    for beta in (0.9, 0.8):
        cached_synthesize(aug, "decay", beta, cache=cache)
    assert cache.hits == 1 and cache.misses == 1


def _writer(directory: str, key: str, tag: int, rounds: int) -> None:
    cache = SynthesisCache(directory)
    for k in range(rounds):
        arrays = {"x": np.full(5000, float(tag)), "k": np.array([k])}
        assert cache.put("synthesis", key, arrays, {"writer": tag})


def test_concurrent_writers_leave_a_whole_entry(tmp_path):
    directory, key = str(tmp_path / "shared"), "0" * 64
    ctx = multiprocessing.get_context("spawn")
    procs = [ctx.Process(target=_writer, args=(directory, key, tag, 40)) for tag in (1, 2)]
    for p in procs:
        p.start()
    reader = SynthesisCache(directory)
    seen = 0
    while any(p.is_alive() for p in procs):
        entry = reader.get("synthesis", key)
        if entry is not None:  # every entry read while they write is whole
            arrays, meta = entry
            assert np.all(arrays["x"] == meta["writer"])
            seen += 1
    for p in procs:
        p.join()
        assert p.exitcode == 0
    arrays, meta = SynthesisCache(directory).get("synthesis", key)
    assert meta["writer"] in (1, 2) and np.all(arrays["x"] == meta["writer"])
    assert arrays["k"][0] == 39
    assert not [f for f in (tmp_path / "shared" / "synthesis").iterdir() if f.suffix != ".npz"]


def test_no_cache_environment_bypasses_it(aug, solves, tmp_cache, monkeypatch):
    monkeypatch.setenv("TESTBED_NO_CACHE", "1")
    cached_synthesize(aug, "decay", 0.9)
    cached_synthesize(aug, "decay", 0.9)
    assert len(solves) == 2 and not tmp_cache.exists()
    monkeypatch.setenv("TESTBED_NO_CACHE", "0")
    cached_synthesize(aug, "decay", 0.9)
    assert tmp_cache.exists()


def test_disabled_cache_object_bypasses_it(aug, solves, tmp_cache):
    for cache in (False, SynthesisCache(enabled=False)):
        cached_synthesize(aug, "decay", 0.9, cache=cache)
    assert len(solves) == 2 and not tmp_cache.exists()


def test_certified_decay_is_cached(solves):
    aug = augmented_model(random_model(2, q=1))  # one rule: the vertex is the rule
    res = cached_synthesize(aug, "decay", 0.9)
    first = cached_certified_decay(aug, res.gains, aug.Qt, region=0.5)
    n = len(solves)
    second = cached_certified_decay(aug, res.gains, aug.Qt, region=0.5)
    assert len(solves) == n and first.certified
    assert_identical(first, second)
    cached_certified_decay(aug, res.gains, aug.Qt, region=0.25)  # another setting: solved
    assert len(solves) > n


def test_location_defaults_to_the_user_cache_dir(monkeypatch, tmp_path):
    monkeypatch.delenv("TESTBED_CACHE_DIR")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    if sys.platform.startswith("linux"):
        assert cache_directory() == tmp_path / "xdg" / "ts-observer-testbed"
        monkeypatch.delenv("XDG_CACHE_HOME")
        monkeypatch.setenv("HOME", str(tmp_path))
        assert cache_directory() == tmp_path / ".cache" / "ts-observer-testbed"


def test_entries_hold_no_pickle(aug, tmp_cache):
    cached_synthesize(aug, "decay", 0.9)
    (path,) = (tmp_cache / "synthesis").glob("*.npz")
    with np.load(path, allow_pickle=False) as z:
        assert all(z[name].dtype != object for name in z.files)
    arrays, meta = encode(cached_synthesize(aug, "decay", 0.9))
    assert set(arrays) == {"gains", "psi_radii", "lyapunov.P"} and meta["dicts"] == ["lyapunov"]


def test_checking_the_solver_imports_no_cvxpy():
    """Importing observer and the solver check of synthesize (and so a cache hit) import
    neither cvxpy nor scipy: cvxpy is imported only when a problem is built."""
    code = ("import sys, observer, observer.cache; from observer.synthesis_solve import "
            "validate_solver; validate_solver('clarabel'); validate_solver('scs'); "
            "print(sorted(m for m in ('cvxpy', 'scipy.stats', 'scipy.sparse') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "[]"


def test_solver_table_agrees_with_cvxpy():
    installed = synthesis.sdp_solvers()
    for name in synthesis.SDP_SOLVER_MODULES:
        assert synthesis.solver_available(name) == (name in installed), name
    assert all(synthesis.solver_available(name) for name in installed)


def test_every_lmi_source_of_the_key_exists():
    """The key's source digest reads every named file (a missing one would make it ``""``,
    a key blind to the LMI code), and every module of the synthesis pipeline is named."""
    from observer import cache_keys

    root = Path(cache_keys.__file__).parent
    assert all((root / name).exists() for name in cache_keys.LMI_SOURCES)
    pipeline = {p.name for p in root.glob("synthesis*.py")}
    assert pipeline <= set(cache_keys.LMI_SOURCES) and len(pipeline) == 5
    assert len(cache_keys._source_digest()) == 64
