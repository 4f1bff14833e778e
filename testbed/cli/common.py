"""What several commands share: a scenario loaded with the command line's overrides, and
the ``--no-cache`` flag of the commands that solve LMIs.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator

from testbed.errors import BadInputError as BadInput

__all__ = [
    "add_no_cache",
    "cache_setting",
    "load_scenario_arg",
]


def load_scenario_arg(scenario_arg, method=None, beta=None, relaxation=None, region_rad=None):
    import math

    from testbed.scenario import load_scenario

    obs = {}
    if method is not None:
        obs["method"] = method
    if beta is not None:
        if not 0 < beta < 1:  # the flag's fault, not the scenario file's
            raise BadInput(f"--beta: the decay rate must lie in (0, 1), got {beta}")
        obs["beta"] = beta
    if relaxation is not None:
        obs["relaxation"] = relaxation
    if region_rad is not None:
        if not 0 < region_rad <= math.pi:  # the flag's fault, not the scenario file's
            raise BadInput(f"--region-rad: the region must lie in (0, pi], got {region_rad}")
        obs["region_rad"] = region_rad
    try:
        return load_scenario(scenario_arg, **({"observer": obs} if obs else {}))
    except BadInput as exc:
        if method == "robust" and "robust_scale" in str(exc):  # the flag's fault
            raise BadInput("--method robust: the scenario has no observer.robust_scale "
                           "(the parameter box the gains must tolerate)") from None
        raise


def add_no_cache(parser) -> None:
    """The ``--no-cache`` flag of the commands that solve LMIs (run, synth, certify, sweep)."""
    parser.add_argument("--no-cache", action="store_true",
                        help="solve every LMI (and scipy's expm and DARE) afresh: neither "
                        "read nor write the on-disk cache ($TESTBED_CACHE_DIR, default "
                        "~/.cache/ts-observer-testbed)")


@contextlib.contextmanager
def cache_setting(no_cache: bool) -> Iterator[None]:
    """``TESTBED_NO_CACHE=1`` while the command runs when ``no_cache`` (so the processes it
    starts, e.g. a sweep's workers, inherit it), restored afterwards."""
    if not no_cache:
        yield
        return
    before = os.environ.get("TESTBED_NO_CACHE")
    os.environ["TESTBED_NO_CACHE"] = "1"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop("TESTBED_NO_CACHE", None)
        else:
            os.environ["TESTBED_NO_CACHE"] = before
