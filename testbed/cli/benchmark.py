"""``testbed benchmark``: every estimator on the test set, and the leaderboard (placeholder).
"""

from __future__ import annotations

__all__ = [
    "add_parser",
    "command",
]


def add_parser(sub) -> None:
    sub.add_parser("benchmark", help="(not yet)")


def command(args) -> int:
    raise NotImplementedError
