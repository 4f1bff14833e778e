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


def test_overlapping_solves_in_threads_restore_standard_output(capfd):
    """Two threads whose solves overlap (A enters, B enters, A leaves, B leaves): the last
    to leave restores, so neither sys.stdout nor descriptor 1 stays on the null device."""
    import threading

    real_stdout = sys.stdout
    a_in, b_in, a_out = threading.Event(), threading.Event(), threading.Event()

    def a():
        with solver_output_silenced():
            a_in.set()
            b_in.wait()
        a_out.set()

    def b():
        a_in.wait()
        with solver_output_silenced():
            b_in.set()
            a_out.wait()
            os.write(1, b"still silenced after A left\n")

    threads = [threading.Thread(target=a), threading.Thread(target=b)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert sys.stdout is real_stdout
    os.write(1, b"restored\n")
    print("python restored")
    assert capfd.readouterr().out == "restored\npython restored\n"


def test_nested_blocks_restore_once():
    real_stdout = sys.stdout
    with solver_output_silenced():
        with solver_output_silenced():
            pass
        assert sys.stdout is not real_stdout  # the outer block still silences
    assert sys.stdout is real_stdout
