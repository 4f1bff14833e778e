"""The testbed's exception types, each mapped to one exit code of the CLI.

Every error a user can cause is a :class:`BadInputError` (exit 2); a run that breaks while
it simulates is a :class:`RunFailedError` (exit 1). Both subclass a built-in exception so
that callers who catch ``ValueError`` keep working (as ``control.exception`` does).
The CLI picks the exit code from the type (:func:`exit_code`), never from where it caught.
"""

from __future__ import annotations

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_FAIL",
    "EXIT_OK",
    "BadInputError",
    "PlantModelError",
    "RunFailedError",
    "SweepError",
    "TestbedError",
    "TuneError",
    "exit_code",
]

EXIT_OK, EXIT_FAIL, EXIT_BAD_INPUT = 0, 1, 2


class TestbedError(Exception):
    """Base of the testbed's errors; ``exit_status`` is the CLI's exit code."""

    __test__ = False  # not a pytest test class despite the name
    exit_status = EXIT_FAIL


class BadInputError(TestbedError, ValueError):
    """Bad user input (a file, a field, a flag): one line naming it; exit 2."""

    exit_status = EXIT_BAD_INPUT


class PlantModelError(BadInputError):
    """An MJCF the plant or the observer's model builder cannot use (file and element named)."""


class SweepError(BadInputError):
    """A sweep file or one of its members is invalid (file and field named)."""


class TuneError(BadInputError):
    """A tune file, its sets or its estimators are invalid (file and field named)."""


class RunFailedError(TestbedError, RuntimeError):
    """The simulation or the observer broke during a run (not bad input); exit 1."""

    exit_status = EXIT_FAIL


def exit_code(exc: BaseException) -> int:
    """The CLI exit code for an exception: its ``exit_status``, else 1."""
    return getattr(exc, "exit_status", EXIT_FAIL)
