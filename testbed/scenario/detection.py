"""The ``[detection]`` table of a scenario and the calibrated thresholds files it reads.

``[detection]`` turns every estimator's fault estimate into alarms by one rule (the same
for every estimator; ``docs/diagnosis.md`` has the formulas): a statistic per fault channel
(``"band"``: ``|fh|``; ``"cusum"``: a two-sided CUSUM of ``fh`` with reference value
``cusum_drift``), an exceedance when it is above the channel's threshold, an alarm raised
after ``persistence`` consecutive exceedances and cleared after as many consecutive
samples without one. Without ``[detection]`` nothing is detected and the run's outputs
are those of a testbed without this module.

The thresholds are calibrated (``testbed calibrate``), not typed in: ``thresholds`` names a
shipped file (``testbed/diagnosis/thresholds/<name>.toml``, default ``"default"``) or a
``.toml`` path relative to the scenario file, or ``"none"``; ``[detection.threshold.<est>]``
overrides an estimator's. A thresholds file states the rule and the sample time it was
calibrated for; a scenario with another rule is refused (exit 2), because a threshold is
only meaningful for the rule it was calibrated with.
"""

from __future__ import annotations

import functools
import math
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationError, model_validator

from testbed.errors import BadInputError
from testbed.scenario.faults import FaultConfig
from testbed.scenario.fields import NonNegative, Positive, Strict
from testbed.scenario.paths import THRESHOLDS_DIR

__all__ = [
    "DetectionConfig",
    "DetectionRule",
    "ThresholdsFile",
    "check_detection",
    "load_thresholds_file",
    "resolve_thresholds",
    "thresholds_path",
]

FaultName = Literal["fa", "fs"]
Persistence = Annotated[int, Field(ge=1, le=1000)]


class DetectionRule(Strict):
    """The decision rule a threshold belongs to (``docs/diagnosis.md``, "Decision rule")."""

    statistic: Literal["band", "cusum"] = "band"
    persistence: Persistence = 3
    cusum_drift: dict[FaultName, Positive] = {}
    #: The CUSUM's cap, a multiple of the threshold (> 1): an alarm clears within
    #: ``(cap - 1) tau / nu`` samples after the fault ends.
    cusum_cap: Annotated[float, Field(gt=1, le=1000)] = 2.0

    @model_validator(mode="after")
    def _drift(self):
        if self.statistic == "cusum" and not self.cusum_drift:
            raise ValueError("cusum_drift: statistic 'cusum' needs a reference value per "
                             "fault channel, e.g. { fa = 0.05, fs = 0.005 }")
        if self.statistic == "band" and self.cusum_drift:
            raise ValueError("cusum_drift: only for statistic = 'cusum'")
        if self.statistic == "band" and self.cusum_cap != 2.0:
            raise ValueError("cusum_cap: only for statistic = 'cusum'")
        return self


class DetectionConfig(DetectionRule):
    """``[detection]``: the rule, where its thresholds come from, scoring and bounds.

    ``arm_after_s``: alarms before it are ignored (the estimators converge from their
    initial estimate); every fault must start after it. ``clear_allowance_s``: an alarm
    within this time after a fault ends is still that fault's, not a false one.
    ``judge``: the estimators whose detection the bounds ``max_missed``,
    ``max_false_alarms`` and ``max_delay_s`` judge (default: ``bounds.judge``'s); with no
    bound set, detection is reported and judges nothing.
    """

    thresholds: str = "default"
    threshold: dict[str, dict[FaultName, NonNegative]] = {}
    arm_after_s: NonNegative = 5.0
    clear_allowance_s: NonNegative = 1.0
    judge: list[str] | None = None
    max_missed: Annotated[int, Field(ge=0)] | None = None
    max_false_alarms: Annotated[int, Field(ge=0)] | None = None
    max_delay_s: Positive | None = None

    @property
    def rule(self) -> DetectionRule:
        """The decision rule alone (what a thresholds file is calibrated for)."""
        return DetectionRule(statistic=self.statistic, persistence=self.persistence,
                             cusum_drift=self.cusum_drift, cusum_cap=self.cusum_cap)

    @property
    def bounded(self) -> bool:
        """True when a detection bound is set (the verdict then includes detection)."""
        return any(v is not None for v in (self.max_missed, self.max_false_alarms,
                                          self.max_delay_s))


def check_detection(cfg: DetectionConfig, faults: list[FaultConfig],
                    fault_names: tuple[str, ...], baselines: list[str]) -> None:
    """Cross-checks of ``[detection]`` against the rest of the scenario (``ValueError``)."""
    # A "module:Class" spec's name is known once resolved: names are then checked when the
    # run is built (testbed.run.build), here only when every baseline is a plain name.
    estimators = None if any(":" in b for b in baselines) else ["ts", *baselines]
    for k, f in enumerate(faults):
        if f.start_s < cfg.arm_after_s:
            raise ValueError(f"detection.arm_after_s: faults[{k}] starts at {f.start_s:g} s, "
                             f"before the detector is armed ({cfg.arm_after_s:g} s)")
    for name in cfg.cusum_drift:
        if name not in fault_names:
            raise ValueError(f"detection.cusum_drift.{name}: this scenario has no fault {name!r}")
    for est, table in cfg.threshold.items():
        if estimators is not None and est not in estimators:
            raise ValueError(f"detection.threshold.{est}: not an estimator of this scenario "
                             f"(one of {', '.join(estimators)})")
        for name in table:
            if name not in fault_names:
                raise ValueError(f"detection.threshold.{est}.{name}: this scenario has no "
                                 f"fault {name!r}")
    for est in cfg.judge or []:
        if estimators is not None and est not in estimators:
            raise ValueError(f"detection.judge: {est!r} is not an estimator of this scenario "
                             f"(one of {', '.join(estimators)})")


# ------------------------------------------------------------------ thresholds files
class _Conditions(Strict):
    sample_time_s: Positive


class ThresholdsFile(Strict):
    """A calibrated thresholds file (written by ``testbed calibrate``).

    ``thresholds[estimator][fault]`` is the threshold of the rule ``rule`` at sample time
    ``conditions.sample_time_s``; ``provenance`` says how it was calibrated.
    """

    rule: DetectionRule
    conditions: _Conditions
    thresholds: dict[str, dict[FaultName, NonNegative]]
    provenance: dict[str, Any] = {}


def thresholds_path(name: str, scenario_path: str | Path | None) -> Path | None:
    """The file ``detection.thresholds`` names: a ``.toml`` path relative to the scenario
    file, else ``testbed/diagnosis/thresholds/<name>.toml``; None for ``"none"``."""
    if name == "none":
        return None
    if name.endswith(".toml"):
        base = Path(scenario_path).parent if scenario_path else Path.cwd()
        return (base / name).resolve()
    return THRESHOLDS_DIR / f"{name}.toml"


def load_thresholds_file(path: Path) -> ThresholdsFile:
    """Read and check a thresholds file; one line naming the file and the field if bad."""
    stamp = path.stat().st_mtime_ns if path.is_file() else None
    return _load_cached(Path(path), stamp)


@functools.lru_cache(maxsize=32)
def _load_cached(path: Path, _stamp: int | None) -> ThresholdsFile:
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise BadInputError(f"{path}: cannot read: {exc.strerror or exc}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise BadInputError(f"{path}: not valid TOML: {exc}") from None
    try:
        return ThresholdsFile.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(p) for p in first["loc"])
        raise BadInputError(f"{path}: {loc}: {first['msg'].removeprefix('Value error, ')}"
                            ) from None


def resolve_thresholds(cfg: DetectionConfig, *, estimators: list[str], fault_names,
                       sample_time: float, scenario_path: str | Path | None
                       ) -> tuple[dict[str, dict[str, float]], Path | None]:
    """Every estimator's thresholds, per fault: ``[detection.threshold.<est>]`` over the
    calibrated file's; and the file used.

    Raises
    ------
    BadInputError
        The file is missing or invalid, was calibrated for another rule or sample time, or
        lacks an estimator or fault that no override gives (the message names the file and
        the field).
    """
    where = f"{scenario_path}: detection.thresholds"
    path = thresholds_path(cfg.thresholds, scenario_path)
    calibrated: dict[str, dict[str, float]] = {}
    if path is not None:
        if not path.is_file():
            raise BadInputError(f"{where}: no thresholds file {path} (testbed calibrate "
                                "writes one)")
        file = load_thresholds_file(path)
        if file.rule != cfg.rule:
            raise BadInputError(f"{where}: {path.name} was calibrated for {_rule_text(file.rule)}"
                                f", the scenario asks {_rule_text(cfg.rule)}")
        if not math.isclose(file.conditions.sample_time_s, sample_time, rel_tol=1e-12):
            raise BadInputError(f"{where}: {path.name} was calibrated at sample time "
                                f"{file.conditions.sample_time_s:g} s, the scenario samples "
                                f"at {sample_time:g} s")
        skip = file.provenance.get("skip_s")
        if isinstance(skip, (int, float)) and cfg.arm_after_s < skip - 1e-9:
            raise BadInputError(f"{scenario_path}: detection.arm_after_s: {cfg.arm_after_s:g} s "
                                f"is before {path.name}'s calibration left out ({skip:g} s of "
                                "convergence): the thresholds do not cover that transient")
        calibrated = {k: dict(v) for k, v in file.thresholds.items()}
    out = {}
    for est in estimators:
        merged = {**calibrated.get(est, {}), **cfg.threshold.get(est, {})}
        missing = [f for f in fault_names if f not in merged]
        if missing:
            source = path.name if path is not None else "thresholds = 'none'"
            raise BadInputError(f"{where}: {source} has no threshold for estimator {est!r}, "
                                f"fault {missing[0]!r} (calibrate it with testbed calibrate, "
                                f"or set detection.threshold.{est}.{missing[0]})")
        out[est] = {f: float(merged[f]) for f in fault_names}
    return out, path


def _rule_text(rule: DetectionRule) -> str:
    drift = (f", cusum_drift {dict(rule.cusum_drift)}, cusum_cap {rule.cusum_cap:g}"
             if rule.cusum_drift else "")
    return f"statistic {rule.statistic!r}, persistence {rule.persistence}{drift}"
