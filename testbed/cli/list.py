"""``testbed list``: the scenarios, one line each.
"""

from __future__ import annotations

from testbed.errors import EXIT_OK

__all__ = [
    "add_parser",
    "command",
]


def add_parser(sub) -> None:
    sub.add_parser("list", help="the scenarios, one line each")


def command(args) -> int:
    from testbed.scenario import ScenarioError, list_scenarios, load_scenario

    for path in list_scenarios():
        try:
            s = load_scenario(path)
            print(f"{s.name:22s} expect {s.expect:4s}  {s.description}")
        except ScenarioError as exc:
            print(f"{path.stem:22s} INVALID     {exc}")
    return EXIT_OK
