"""The solvers' console output stays off standard output (observer.solver_output)."""

from __future__ import annotations

import ctypes
import os
import sys

import pytest

from observer.solver_output import solver_output_silenced
from testbed.cli import main


def _c_printf(text: bytes) -> None:
    """What SCS does: the C library's buffered printf to descriptor 1."""
    ctypes.CDLL(None).printf(text)


@pytest.mark.skipif(sys.platform == "win32", reason="the C library is not found by name")
def test_descriptor_1_and_c_printf_are_silenced_inside_only(capfd):
    os.write(1, b"before\n")
    with solver_output_silenced():
        os.write(1, b"solver line\n")
        _c_printf(b"C solver line\n")
        print("python line")
    _c_printf(b"")  # nothing buffered is left to come out later
    os.write(1, b"after\n")
    out, err = capfd.readouterr()
    assert out == "before\nafter\n" and err == ""


def test_descriptor_1_is_restored_after_a_raise(capfd):
    with pytest.raises(RuntimeError), solver_output_silenced():
        raise RuntimeError("the solver raised")
    os.write(1, b"still here\n")
    assert capfd.readouterr().out == "still here\n"


def test_a_failing_l2_run_prints_no_solver_line(tmp_path, capfd):
    """`testbed run paper --method l2 --beta 0.8`: Clarabel and SCS raise; SCS's C code
    printed "ERROR: could not determine problem status." on stdout."""
    args = ["run", "paper", "--method", "l2", "--beta", "0.8", "--no-rrd", "--quiet",
            "--no-cache", "--out", str(tmp_path / "l2")]
    assert main(args) == 1
    out, err = capfd.readouterr()
    assert out == ""
    assert err.splitlines() == ["testbed run: solver failure: l2: every solver raised an "
                                "error (CLARABEL, SCS)"]
