"""The tune's objective: a pure function of an estimator's summary metrics on each member.

For one estimator on one design member ``m`` (its ``estimators.<name>`` entry of
``summary.json``, :func:`member_metrics`), with ``s_c`` the largest ``|magnitude|`` of the
fault windows of channel ``c`` in the member (:attr:`Objective.scale` when ``c`` has none)::

    settle_m = max over checked fault events of settle_time_s
               (an event that never settles: the time from it to the next event or the
               end of the run, the longest settle time it could have had)
    steady_m = mean over fault channels c of max_abs_error_after_settling_c / s_c
    cross_m  = max over events on a channel a, and channels b != a, of peak_error_b / s_b
    J_m      = settle * settle_m / settle_ref_s + steady * steady_m + cross * cross_m

and the trial's objective is the mean of ``J_m`` over the design members. ``settle_m`` is
the settle time of :mod:`testbed.run.metrics` (within ``band_rel * |step|``), ``steady_m``
its error after settling, ``cross_m`` the peak error of the *other* channel within
``transient_s`` of an event (cross-coupling). A member whose run failed, or whose metric
is missing or not finite, scores :attr:`Objective.failed`. With the default weights an
error after settling of one band (``0.05 * step``) costs as much as settling in
``settle_ref_s``.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

__all__ = ["Objective", "member_metrics", "member_objective", "member_terms", "objective"]


@dataclass(frozen=True)
class Objective:
    """The objective's weights and references (module docstring)."""

    settle: float = 1.0          # weight of settle_m / settle_ref_s
    steady: float = 20.0         # weight of steady_m (1 / band_rel: one band = 1)
    cross: float = 1.0           # weight of cross_m
    settle_ref_s: float = 0.3    # s: the paper's settle claim
    failed: float = 1000.0       # J_m of a member whose run or metric failed
    scale: dict[str, float] = field(default_factory=lambda: {"fa": 0.3, "fs": 0.05})

    @classmethod
    def from_table(cls, table: dict[str, Any]) -> Objective:
        """From an ``[objective]`` table; a ``ValueError`` names the bad field."""
        for key, value in table.items():
            if key == "scale":
                if not isinstance(value, dict) or not all(
                        _positive(v) for v in value.values()):
                    raise ValueError(f"{key}: needs a table of positive numbers per fault")
                continue
            weight = key in ("settle", "steady", "cross")
            if not (_positive(value) or (weight and value == 0 and not isinstance(value, bool))):
                raise ValueError(f"{key}: needs a {'non-negative' if weight else 'positive'} "
                                 f"number, got {value!r}")
        merged = {**cls().scale, **table.get("scale", {})}
        return cls(**{**table, "scale": merged})

    def as_dict(self) -> dict[str, Any]:
        """The fields as a plain table (provenance)."""
        return asdict(self)

    def describe(self) -> str:
        """One line: the formula with these weights."""
        return (f"mean over design members of {self.settle:g} * settle / {self.settle_ref_s:g} s"
                f" + {self.steady:g} * steady / step + {self.cross:g} * cross / step "
                f"(never settled = until the next event, failed member = {self.failed:g})")


def _positive(value: Any) -> bool:
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value) and value > 0)


def member_metrics(summary: dict, name: str) -> dict[str, Any]:
    """What the objective reads of one estimator in one run's summary (JSON-able).

    ``events``: per checked fault event its channel, kind, time, magnitude, settle time and
    peak error per channel; ``horizon_s``: the run's last sample time; ``steady``: per fault
    its error after settling; ``cost_per_sample_us`` (reported, never in the objective);
    ``failure``: why there is nothing to score, or None.
    """
    est = (summary.get("estimators") or {}).get(name)
    failure = None
    if est is None:
        failure = summary.get("failure") or f"no metrics for estimator {name!r}"
    elif est.get("failure"):
        failure = est["failure"]
    elif name == "ts" and not summary["synthesis"]["feasible"]:
        failure = "no feasible T-S design"
    if failure is not None:
        return {"failure": str(failure)}
    faults = [f for f in ("fa", "fs") if f in est["peak_transient_error"]]
    return {
        "failure": None,
        "events": [{"name": e["name"], "event": e["event"], "onset_s": e["onset_s"],
                    "magnitude": e["magnitude"], "settle_time_s": e["settle_time_s"],
                    "peak_error": e["peak_error"]} for e in est["events"]],
        "horizon_s": (summary["samples"] - 1) * summary["sample_time_s"],
        "steady": {f: est["signals"][f]["max_abs_error_after_settling"] for f in faults},
        "cost_per_sample_us": est.get("cost_per_sample_us"),
    }


def _steps(metrics: dict, obj: Objective) -> dict[str, float]:
    steps = dict(obj.scale)
    seen: dict[str, float] = {}
    for e in metrics["events"]:
        seen[e["name"]] = max(seen.get(e["name"], 0.0), abs(e["magnitude"] or 0.0))
    steps.update({k: v for k, v in seen.items() if v > 0})
    return steps


def _settle(event: dict, times: list[float]) -> float:
    """The event's settle time, or if it never settled the time to the next event (or
    the end of the run): the longest it could have taken."""
    if event["settle_time_s"] is not None:
        return event["settle_time_s"]
    later = [t for t in times if t > event["onset_s"] + 1e-12]
    return (later[0] if later else event["onset_s"]) - event["onset_s"]


def member_terms(metrics: dict, obj: Objective) -> dict[str, float] | None:
    """``settle_m`` (s), ``steady_m`` and ``cross_m`` of one member (module docstring);
    None when the member failed or a metric is missing or not finite."""
    if metrics.get("failure") is not None:
        return None
    steps = _steps(metrics, obj)
    times = sorted({e["onset_s"] for e in metrics["events"]} | {metrics["horizon_s"]})
    settles = [_settle(e, times) for e in metrics["events"]]
    steady = [None if v is None else v / steps[f] for f, v in metrics["steady"].items()]
    cross = [v / steps[b] for e in metrics["events"] for b, v in e["peak_error"].items()
             if b != e["name"] and v is not None]
    terms = {"settle": max(settles, default=0.0),
             "steady": math.nan if None in steady or not steady else sum(steady) / len(steady),
             "cross": max(cross, default=0.0)}
    return terms if all(math.isfinite(v) for v in terms.values()) else None


def member_objective(metrics: dict, obj: Objective) -> float:
    """``J_m`` of one member (module docstring)."""
    terms = member_terms(metrics, obj)
    if terms is None:
        return obj.failed
    return (obj.settle * terms["settle"] / obj.settle_ref_s + obj.steady * terms["steady"]
            + obj.cross * terms["cross"])


def objective(members: list[dict], obj: Objective) -> float:
    """The trial's objective: the mean of :func:`member_objective` over the members."""
    if not members:
        raise ValueError("objective: no member to score")
    return sum(member_objective(m, obj) for m in members) / len(members)
