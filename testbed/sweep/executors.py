"""Where a sweep's members run: ``concurrent.futures``-style executors.

* ``local`` (default): a process pool on this machine (``forkserver`` workers that import
  the member runner once, so a worker pays the imports once, not per member);
* ``dask``: ``dask.distributed`` (``pip install -e ".[dask]"``); with ``address`` the
  scheduler at that address (``tcp://host:8786``), else a ``LocalCluster`` of
  ``workers`` single-threaded worker processes on this machine;
* ``ray``: Ray (``pip install -e ".[ray]"``); with ``address`` (``auto`` or
  ``ray://host:10001``) that cluster, else a local instance with ``workers`` CPUs.

Each executor's ``submit(fn, *args)`` returns a :class:`concurrent.futures.Future`, and
``capacity`` is how many members it runs at once. Which executor ran a member never
changes its row: members are independent and seeded by their scenario.
"""

from __future__ import annotations

import concurrent.futures as cf
import logging
import multiprocessing
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from testbed.errors import BadInputError

__all__ = ["EXECUTORS", "check_executor", "default_workers", "open_executor"]

EXECUTORS = ("local", "dask", "ray")
#: The module every worker imports before its first member.
WORKER_MODULE = "testbed.sweep.worker"


def default_workers() -> int:
    """The CPUs this process may use."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class _LocalExecutor:
    def __init__(self, workers: int):
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload([WORKER_MODULE])
        self._pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=context)
        self.capacity = workers

    def submit(self, fn: Callable, *args) -> cf.Future:
        return self._pool.submit(fn, *args)

    def close(self, cancel: bool) -> None:
        if cancel:
            # Stop the members in flight too (their rows are lost, the others are on disk);
            # shutdown alone would leave the interpreter waiting for them at exit.
            for process in list((self._pool._processes or {}).values()):
                process.terminate()
        self._pool.shutdown(wait=not cancel, cancel_futures=cancel)


class _DaskExecutor:
    def __init__(self, workers: int, address: str | None):
        distributed = _optional_import("distributed", "dask")
        self._cluster = None
        if address is None:
            self._cluster = distributed.LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True,
                dashboard_address=None, silence_logs=logging.ERROR)
            address = self._cluster.scheduler_address
        try:
            self._client = distributed.Client(address, timeout="20s")
        except OSError as exc:
            if self._cluster is not None:
                self._cluster.close()
            raise BadInputError(f"--address {address}: cannot reach a Dask scheduler: "
                                f"{exc}") from None
        self._executor = self._client.get_executor(pure=False)
        self.capacity = max(1, sum(self._client.nthreads().values()))

    def submit(self, fn: Callable, *args) -> cf.Future:
        return self._executor.submit(fn, *args)

    def close(self, cancel: bool) -> None:
        try:
            self._executor.shutdown(wait=not cancel)
            self._client.close()
        finally:
            if self._cluster is not None:
                self._cluster.close()


class _RayExecutor:
    def __init__(self, workers: int, address: str | None):
        ray = _optional_import("ray", "ray")
        self._ray = ray
        self._started = not ray.is_initialized()
        if self._started:
            options = {"address": address} if address else {"num_cpus": workers}
            try:
                ray.init(**options, include_dashboard=False, log_to_driver=False,
                         logging_level=logging.ERROR)
            except ConnectionError as exc:
                raise BadInputError(f"--address {address}: cannot reach a Ray cluster: "
                                    f"{exc}") from None
        self._remote: dict[Callable, object] = {}
        self._refs: list = []
        self.capacity = max(1, int(ray.available_resources().get("CPU", workers)))

    def submit(self, fn: Callable, *args) -> cf.Future:
        if fn not in self._remote:
            self._remote[fn] = self._ray.remote(num_cpus=1)(fn)
        ref = self._remote[fn].remote(*args)
        self._refs.append(ref)
        return ref.future()

    def close(self, cancel: bool) -> None:
        if cancel:
            for ref in self._refs:
                self._ray.cancel(ref, force=True)
        if self._started:
            self._ray.shutdown()


def _optional_import(module: str, extra: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise BadInputError(f"--executor {extra}: {module} is not installed "
                            f'(pip install -e ".[{extra}]")') from None


def check_executor(kind: str, workers: int | None, address: str | None) -> None:
    """Refuse bad executor options before anything runs or is written.

    Raises
    ------
    BadInputError
        Unknown kind, ``address`` with ``local``, fewer than one worker, or a package
        the sweep or the kind needs is not installed.
    """
    import importlib.util

    for module in ("pyarrow", "tqdm"):
        if importlib.util.find_spec(module) is None:
            raise BadInputError(f"sweep: {module} is not installed (a dependency of the "
                                "package: reinstall it, pip install -e .)")
    if kind not in EXECUTORS:
        raise BadInputError(f"--executor: unknown executor {kind!r} (one of "
                            f"{', '.join(EXECUTORS)})")
    if kind == "local" and address is not None:
        raise BadInputError("--address: only for --executor dask or ray")
    if workers is not None and workers < 1:
        raise BadInputError(f"--workers: needs at least 1, got {workers}")
    module = {"dask": "distributed", "ray": "ray"}.get(kind)
    if module is not None and importlib.util.find_spec(module) is None:
        raise BadInputError(f"--executor {kind}: {module} is not installed "
                            f'(pip install -e ".[{kind}]")')


@contextmanager
def open_executor(kind: str = "local", workers: int | None = None,
                  address: str | None = None) -> Iterator:
    """An executor of ``kind`` with ``workers`` workers (or the cluster at ``address``).

    On leaving normally the executor waits for its work; on an exception (Ctrl-C
    included) it cancels what has not run and stops the workers it started.

    Raises
    ------
    BadInputError
        See :func:`check_executor`.
    """
    check_executor(kind, workers, address)
    workers = workers or default_workers()
    if kind == "local":
        executor = _LocalExecutor(workers)
    elif kind == "dask":
        executor = _DaskExecutor(workers, address)
    else:
        executor = _RayExecutor(workers, address)
    try:
        yield executor
    except BaseException:
        executor.close(cancel=True)
        raise
    executor.close(cancel=False)
