"""Command line: ``testbed run | sweep | synth | certify | list | report | tune |
calibrate | benchmark`` (also ``python -m testbed``).

Exit codes: 0 success (run: every bound holds; synth: feasible), 1 a bound failed or the
LMI is infeasible, 2 bad input (one line on stderr, nothing written).

One module per command (:mod:`testbed.cli.run`, ...), in :data:`_COMMANDS`.
"""

from __future__ import annotations

import argparse
import gc
import os
import sys
import tomllib

# The testbed's matrices are small (a few rows): OpenBLAS's worker threads only add
# latency, and on a shared machine a lot of it (a 6x6 triangular solve of scipy: ~30 ms with
# its default threads under load, 20 us with one).  Set before numpy and scipy load their
# OpenBLAS (no command module imports them at import time); a user's own setting wins, and
# a sweep's worker processes inherit it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
# No command renders with MuJoCo's OpenGL (the recordings are Rerun's): without this, importing
# mujoco loads GLFW, whose import runs a subprocess to read the library's version (~0.08 s of
# every command that steps the robot, measured 2026-12-16).  A user's own setting wins.
os.environ.setdefault("MUJOCO_GL", "disable")

from testbed.cli import benchmark, calibrate, certify, report, run, sweep, synth, tune
from testbed.cli import list as list_command
from testbed.cli.common import cache_setting
from testbed.errors import EXIT_BAD_INPUT, EXIT_FAIL, EXIT_OK, TestbedError, exit_code
from testbed.errors import RunFailedError as RunFailed

__all__ = [
    "entry",
    "main",
]

#: The commands, in the order of ``testbed --help``: each module has ``add_parser(sub)``
#: and ``command(args) -> exit code`` and imports what it runs inside ``command``.
_COMMANDS = {"run": run, "synth": synth, "certify": certify, "list": list_command, "sweep": sweep,
             "report": report, "tune": tune, "calibrate": calibrate, "benchmark": benchmark}


class _OneLineParser(argparse.ArgumentParser):
    """argparse with its errors on one line (no usage block), exit 2."""

    def error(self, message: str):
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {' '.join(message.split())} "
                                  f"(see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    p = _OneLineParser(
        prog="testbed",
        description="MuJoCo-in-the-loop validation of fuzzy fault-estimation observers "
        "for discrete-time T-S singular models.",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_OneLineParser)
    for command in _COMMANDS.values():
        command.add_parser(sub)
    return p


def _one_line(exc: BaseException) -> str:
    """The message on one line (MuJoCo's XML errors span several)."""
    return " ".join(str(exc).split())


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``testbed`` console script."""
    args = _parser().parse_args(argv)
    _quiet_libraries()
    try:
        with cache_setting(getattr(args, "no_cache", False)):
            return _COMMANDS[args.command].command(args)
    except KeyboardInterrupt:
        print(f"testbed {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `testbed list | head`: the reader left, nothing is wrong
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
    except Exception as exc:  # every error becomes one line; its type picks the exit code
        code, label = _classify(exc)
        if code is None:
            raise
        print(f"testbed {args.command}: {label}{_one_line(exc)}", file=sys.stderr)
        return code


def entry() -> int:
    """The console script ``testbed`` and ``python -m testbed``: :func:`main`, then the
    process exits.

    The cyclic garbage collector runs less often (a young generation of 200 000 objects
    instead of 700, as mypy does): a command imports a few hundred thousand objects
    (pydantic, the LMI code, Rerun) that live as long as the process, and the collector
    went over them in about 205 collections, 90-145 ms of a default ``testbed run``
    (measured 2026-12-16 with ``gc.callbacks``; none at this threshold).  Garbage without
    cycles is freed at once as always.  After the command every object alive is moved
    out of the collector's reach (``gc.freeze()``): the interpreter's shutdown otherwise
    runs it over all of them once more, 0.2 s (0.02 s after the freeze); the memory goes
    back to the system with the process.  Neither in :func:`main`, which tests call in a
    process that lives on.
    """
    gc.set_threshold(200_000, 30, 30)
    code = main()
    gc.freeze()
    return code


def _quiet_libraries() -> None:
    """Keep stderr to the one line a command owes: what the libraries would print there is
    reported in the summary instead (MuJoCo's warnings in ``mujoco_warnings``, a run that
    blew up in ``failure``).  MuJoCo's own handler (which would append to
    ``MUJOCO_LOG.TXT`` in the working directory) is replaced wherever the testbed compiles
    or steps a model (:func:`testbed.robot.elements.keep_mujoco_warnings_in_the_counters`),
    so a command that needs no MuJoCo (``--help``, ``list``) does not import it."""
    import logging
    import warnings

    warnings.filterwarnings("ignore", category=RuntimeWarning)
    logging.getLogger("cvxpy").setLevel(logging.ERROR)


def _classify(exc: BaseException) -> tuple[int | None, str]:
    """``(exit code, message prefix)`` of an exception, by its type; ``None``: a bug."""
    from observer.exceptions import DivergenceError, ObserverError, SynthesisError

    if isinstance(exc, RunFailed):
        return exit_code(exc), ""
    if isinstance(exc, SynthesisError):
        return EXIT_FAIL, "solver failure: "
    if isinstance(exc, DivergenceError):
        return EXIT_FAIL, "the estimate diverged: "
    if isinstance(exc, TestbedError):  # each testbed error states its exit code
        return exit_code(exc), "error: "
    if isinstance(exc, ObserverError | OSError | tomllib.TOMLDecodeError):
        return EXIT_BAD_INPUT, "error: "
    return None, ""


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
