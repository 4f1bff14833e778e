"""The solvers' own console output, kept off the process's standard output.

SCS prints from its C code even with cvxpy's ``verbose=False`` (e.g. "ERROR: could not
determine problem status." when it gives up): its Python extension routes that ``printf``
to ``sys.stdout`` (``PySys_WriteStdout``), and a solver's C or Rust code may write to
file descriptor 1 itself.  A program whose standard output is its result (``testbed run``,
``testbed synth`` writing JSON) must carry only its own lines, and what the solver says is
already in the status it returns (reported, and every point verified), so
:func:`solver_output_silenced` sends both ``sys.stdout`` and descriptor 1 to the null
device for the duration of a solve.  Both are the process's: the testbed writes its own
standard output outside the solves, and what another thread writes to standard output
while a solve runs is lost too.  Solves in several threads at once are safe: the first to
enter silences, the last to leave restores (a count under a lock), so no thread restores
another's null device.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
import threading
from collections.abc import Iterator

__all__ = ["solver_output_silenced"]


def _flush_c_stdio() -> None:
    """``fflush(NULL)``: the C library's buffered output goes out now (to where descriptor
    1 points at this moment), not after it is restored."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):  # no C library by that name (Windows)
        pass


class _Silencer:
    """The process's one silencing: ``sys.stdout`` and descriptor 1 on the null device
    while at least one block is inside (entries counted under a lock)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._inside = 0
        self._stdout = None  # what sys.stdout was before the first entry
        self._null = None
        self._saved_fd: int | None = None

    def enter(self) -> None:
        with self._lock:
            self._inside += 1
            if self._inside > 1:
                return
            with contextlib.suppress(OSError, ValueError, AttributeError):
                sys.stdout.flush()  # what the program wrote before goes out, not lost
            self._null = open(os.devnull, "w")  # closed by leave()
            self._stdout, sys.stdout = sys.stdout, self._null
            try:
                self._saved_fd = os.dup(1)
            except OSError:  # no descriptor 1 at all (no console): nothing to silence
                self._saved_fd = None
                return
            os.dup2(self._null.fileno(), 1)

    def leave(self) -> None:
        with self._lock:
            self._inside -= 1
            if self._inside > 0:
                return
            if self._saved_fd is not None:
                _flush_c_stdio()  # the C library's buffer goes to the null device, now
                os.dup2(self._saved_fd, 1)
                os.close(self._saved_fd)
                self._saved_fd = None
            sys.stdout, self._stdout = self._stdout, None
            self._null.close()
            self._null = None


_SILENCER = _Silencer()


@contextlib.contextmanager
def solver_output_silenced() -> Iterator[None]:
    """``sys.stdout`` and descriptor 1 on :data:`os.devnull` inside the block, restored
    after (also on a raise); what the program wrote before is flushed first, not lost.
    Re-entrant and safe across threads (module docstring)."""
    _SILENCER.enter()
    try:
        yield
    finally:
        _SILENCER.leave()
