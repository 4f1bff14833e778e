"""The ``[[faults]]`` tables of a scenario: one fault episode each, of one of the fault classes.

Every class and what the observer's fault estimate is scored against is in
``docs/diagnosis.md`` ("Fault classes"). In brief, on ``[start_s, end_s)``:

* ``"step"`` (offset): an additive constant ``magnitude``; within Assumption 2 of the paper
  (piecewise constant additive faults).
* ``"ramp"`` (drift): additive, from 0 to ``magnitude`` over the window; beyond it.
* ``"stuck"`` (sensor): the reading freezes at its value at ``start_s``; beyond it.
* ``"gain"``: on the actuator, loss of effectiveness: the motor receives ``(1 - a) u`` with
  ``a = magnitude`` the lost fraction, ``0 < a <= 1`` (the equivalent additive fault is
  ``-a u``); on the sensor, a gain error: the reading is ``(1 + e) y`` with
  ``e = magnitude``, ``-1 <= e <= 1``, ``e != 0`` (equivalent additive ``e y``). Beyond it.
* ``"noise"`` (sensor precision loss): white Gaussian noise of std ``magnitude`` added to
  the faulty channel (a burst); beyond it.
* ``"intermittent"``: the additive constant ``magnitude`` switched on and off with period
  ``period_s`` and duty ``duty`` (on for ``duty * period_s`` at the start of every period);
  piecewise constant, so within Assumption 2, but each piece may be shorter than the
  observer's settle time.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from testbed.scenario.fields import NonNegative, Positive, Strict

__all__ = ["ADDITIVE_KINDS", "FAULT_KINDS", "FaultConfig", "check_intermittent_pulses", "episodes"]

#: Every fault kind a scenario may name.
FAULT_KINDS = ("step", "ramp", "stuck", "gain", "noise", "intermittent")
#: Kinds whose ``magnitude`` is an additive value in the channel's unit (V or the output's).
ADDITIVE_KINDS = ("step", "ramp", "intermittent")


class FaultConfig(Strict):
    """One fault episode on ``[start_s, end_s)`` (the kinds: module docstring).

    ``channel``: ``"actuator"`` (added to u before the gear) or ``"sensor"`` (on the
    sampling's ``sensor_fault_output``).
    """

    channel: Literal["actuator", "sensor"]
    kind: Literal[FAULT_KINDS] = "step"
    start_s: NonNegative
    end_s: Positive
    magnitude: float = 0.0
    #: ``"intermittent"`` only: the period of the on/off pattern (s) and the fraction of
    #: each period the fault is on, ``0 < duty < 1``.
    period_s: Positive | None = None
    duty: Annotated[float, Field(gt=0, lt=1)] | None = None

    @model_validator(mode="after")
    def _window(self):
        if self.end_s <= self.start_s:
            raise ValueError(f"end_s ({self.end_s}) must be after start_s ({self.start_s})")
        if self.kind in ("stuck", "noise") and self.channel != "sensor":
            raise ValueError(f"a {self.kind} fault is a sensor fault (channel = 'sensor')")
        if self.kind in ADDITIVE_KINDS and self.magnitude == 0.0:
            raise ValueError(f"magnitude must be non-zero for a {self.kind} fault")
        self._check_class_parameters()
        return self

    def _check_class_parameters(self) -> None:
        """The parameters of the gain, noise and intermittent classes (impossible ones out)."""
        m = self.magnitude
        if self.kind == "gain" and self.channel == "actuator" and not 0.0 < m <= 1.0:
            raise ValueError(f"magnitude: an actuator gain fault is the lost fraction a of the "
                             f"input, 0 < a <= 1 (the motor receives (1 - a) u); got {m}")
        if self.kind == "gain" and self.channel == "sensor" and not (-1.0 <= m <= 1.0 and m):
            raise ValueError(f"magnitude: a sensor gain error e scales the reading by (1 + e), "
                             f"-1 <= e <= 1 and e != 0; got {m}")
        if self.kind == "noise" and not m > 0.0:
            raise ValueError(f"magnitude: the std of a noise burst must be > 0; got {m}")
        intermittent = self.kind == "intermittent"
        for name in ("period_s", "duty"):
            given = getattr(self, name) is not None
            if given and not intermittent:
                raise ValueError(f"{name}: only for kind = 'intermittent'")
            if intermittent and not given:
                raise ValueError(f"{name}: an intermittent fault needs period_s and duty")


def check_intermittent_pulses(faults: list[FaultConfig], sample_time: float) -> None:
    """Raise ``ValueError`` naming the fault when an intermittent pulse or gap is shorter
    than one sample (it would fall between two samples and never be seen)."""
    for k, f in enumerate(faults):
        if f.kind != "intermittent":
            continue
        on, off = f.duty * f.period_s, (1.0 - f.duty) * f.period_s
        if min(on, off) < sample_time - 1e-12:
            raise ValueError(f"faults[{k}].duty: on {on:g} s and off {off:g} s per period; "
                             f"both must last at least one sample ({sample_time:g} s)")


def episodes(f: FaultConfig) -> list[tuple[float, float]]:
    """``(onset, end)`` of each episode of ``f``: its window, or each on-pulse of an
    intermittent fault (on for ``duty * period_s`` at the start of every period)."""
    if f.kind != "intermittent":
        return [(f.start_s, f.end_s)]
    out, start = [], f.start_s
    while start < f.end_s - 1e-12:
        out.append((start, min(start + f.duty * f.period_s, f.end_s)))
        start += f.period_s
    return out
