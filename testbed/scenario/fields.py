"""The field types every section of a scenario file shares.

:class:`Strict` refuses unknown keys, NaN and infinity; :data:`StateName` is the robot's
state names (:data:`testbed.robot.names.STATE_NAMES`, checked on import).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field

from testbed.robot.names import STATE_NAMES

__all__ = ["NonNegative", "NoneInToml", "Positive", "StateName", "Strict"]

Positive = Annotated[float, Field(gt=0)]
#: TOML has no null: the string ``"none"`` in a field annotated with this reads as None.
NoneInToml = BeforeValidator(lambda v: None if v == "none" else v)
NonNegative = Annotated[float, Field(ge=0)]
StateName = Literal[
    "motor_angle", "link_angle", "motor_velocity", "link_velocity",
    "motor_acceleration", "link_acceleration",
]


class Strict(BaseModel):
    """A section of a scenario file: no unknown key, no NaN or infinity, frozen."""

    # No NaN or infinity anywhere: a non-finite number is a bad field, named as such.
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)



assert set(StateName.__args__) == set(STATE_NAMES)  # one list of state names
