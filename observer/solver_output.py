"""The solvers' own console output, kept off the process's standard output.

SCS prints from its C code even with cvxpy's ``verbose=False`` (e.g. "ERROR: could not
determine problem status." when it gives up): its Python extension routes that ``printf``
to ``sys.stdout`` (``PySys_WriteStdout``), and a solver's C or Rust code may write to
file descriptor 1 itself.  A program whose standard output is its result (``testbed run``,
``testbed synth`` writing JSON) must carry only its own lines, and what the solver says is
already in the status it returns (reported, and every point verified), so
:func:`solver_output_silenced` sends both ``sys.stdout`` and descriptor 1 to the null
device for the duration of a solve.  Both are the process's: the testbed writes its own
standard output outside the solves.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import sys
from collections.abc import Iterator

__all__ = ["solver_output_silenced"]


def _flush_c_stdio() -> None:
    """``fflush(NULL)``: the C library's buffered output goes out now (to where descriptor
    1 points at this moment), not after it is restored."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError, TypeError):  # no C library by that name (Windows)
        pass


@contextlib.contextmanager
def _descriptor_1_silenced() -> Iterator[None]:
    """Descriptor 1 on :data:`os.devnull` inside the block (unchanged where it cannot be
    duplicated: no console at all)."""
    try:
        saved = os.dup(1)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        _flush_c_stdio()
        os.dup2(saved, 1)
        os.close(saved)


@contextlib.contextmanager
def solver_output_silenced() -> Iterator[None]:
    """``sys.stdout`` and descriptor 1 on :data:`os.devnull` inside the block, restored
    after (also on a raise); what the program wrote before is flushed first, not lost."""
    with contextlib.suppress(OSError, ValueError, AttributeError):
        sys.stdout.flush()
    with open(os.devnull, "w") as null, contextlib.redirect_stdout(null), \
            _descriptor_1_silenced():
        yield
