"""What several commands share: a scenario loaded with the command line's overrides.
"""

from __future__ import annotations

from testbed.errors import BadInputError as BadInput

__all__ = [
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
