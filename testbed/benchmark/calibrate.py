"""``testbed calibrate CAL.toml``: detection thresholds for a target false-alarm rate.

A calibration file is a sweep file (``scenario``, ``[set]``, ``[vary]``, ``[sample]``,
``repetitions``: :mod:`testbed.sweep.spec`) whose members are all fault-free, plus a
``[calibrate]`` table::

    [calibrate]
    name = "default"                       # default: the file's stem
    target_false_alarms_per_hour = 1.0
    window_s = 10.0                        # the windows the maxima are taken over
    method = "gumbel"                      # or "empirical"
    skip_s = 5.0                           # every member's start left out (convergence)
    statistic = "band"                     # the rule, as in [detection]
    persistence = 3

Every member runs (on the sweep executors, resumable: ``--work``), every estimator of the
member (the T-S observer and the base scenario's baselines) gives its fault estimates,
and for each estimator and fault channel the threshold is fitted to the window maxima
(:mod:`testbed.benchmark.extreme`). The thresholds file (read by ``[detection]``) holds the
rule, the sample time, the thresholds and their provenance. ``docs/diagnosis.md`` states
the method and its assumptions.
"""

from __future__ import annotations

import datetime
import hashlib
import itertools
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, ValidationError

from testbed.errors import BadInputError, RunFailedError
from testbed.scenario import REPO_ROOT, read_scenario_data
from testbed.scenario.detection import DetectionRule, ThresholdsFile
from testbed.sweep.spec import Sweep, load_sweep

__all__ = [
    "CalibrateConfig",
    "Calibration",
    "calibrate",
    "calibration_member",
    "display_path",
    "load_calibration",
]


class CalibrateConfig(DetectionRule):
    """The ``[calibrate]`` table (module docstring)."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_-]*$", max_length=100)] | None \
        = None
    target_false_alarms_per_hour: Annotated[float, Field(gt=0)] = 1.0
    window_s: Annotated[float, Field(gt=0)] = 10.0
    method: Literal["gumbel", "empirical"] = "gumbel"
    skip_s: Annotated[float, Field(ge=0)] = 5.0

    @property
    def rule(self) -> DetectionRule:
        """The decision rule being calibrated."""
        return DetectionRule(statistic=self.statistic, persistence=self.persistence,
                             cusum_drift=self.cusum_drift, cusum_cap=self.cusum_cap)


@dataclass(frozen=True)
class Calibration:
    """A loaded calibration file: its settings and its (fault-free) members."""

    path: Path
    name: str
    config: CalibrateConfig
    sweep: Sweep
    sample_time: float


def _config(path: Path, table) -> CalibrateConfig:
    if not isinstance(table, dict):
        raise BadInputError(f"{path}: calibrate: must be a table")
    try:
        return CalibrateConfig.model_validate(table)
    except ValidationError as exc:
        first = exc.errors()[0]
        loc = ".".join(str(p) for p in first["loc"])
        msg = first["msg"].removeprefix("Value error, ")
        raise BadInputError(f"{path}: calibrate{'.' + loc if loc else ''}: {msg}") from None


def _check_members(path: Path, sweep: Sweep, cfg: CalibrateConfig) -> float:
    """Every member fault-free, long enough for a window, one sample time; returns it."""
    faulty = [m for m in sweep.members if m.scenario.faults]
    if len(faulty) == len(sweep.members):
        raise BadInputError(f"{path}: faults: no fault-free member: a calibration runs "
                            "fault-free members only (set faults = [] in [set])")
    if faulty:
        m = faulty[0]
        raise BadInputError(f"{path}: faults: member {m.index} ({m.label()}) has faults; "
                            "every calibration member must be fault-free")
    times = {m.scenario.sampling.sample_time_s for m in sweep.members}
    if len(times) > 1:
        raise BadInputError(f"{path}: sampling.sample_time_s: members sample at "
                            f"{sorted(times)} s; one calibration has one sample time")
    T = times.pop()
    for m in sweep.members:
        if m.scenario.n_samples * T < cfg.skip_s + cfg.window_s - 1e-9:
            raise BadInputError(f"{path}: calibrate.window_s: member {m.index} lasts "
                                f"{m.scenario.horizon_s:g} s, shorter than skip_s + window_s "
                                f"({cfg.skip_s + cfg.window_s:g} s): no window")
    per_sample = cfg.target_false_alarms_per_hour * T / 3600.0
    if not per_sample < 1.0:
        raise BadInputError(f"{path}: calibrate.target_false_alarms_per_hour: "
                            f"{cfg.target_false_alarms_per_hour:g} per hour is {per_sample:.3g}"
                            f" per sample of {T:g} s; it must lie in (0, 1)")
    return T


def load_calibration(path: str | Path, *, baselines: tuple[str, ...] | None = None
                     ) -> Calibration:
    """Read a calibration file and check everything before anything runs.

    ``baselines`` replaces every member's baselines (the estimators to calibrate besides
    the T-S observer); default: the file's.

    Raises
    ------
    BadInputError
        One line naming the file and the field: an unknown or bad ``[calibrate]`` field, a
        target rate outside ``(0, 1)`` per sample, no fault-free member (or a member with
        faults), a member shorter than one window, anything the sweep loader refuses.
    """
    path = Path(path)
    raw = read_scenario_data(path, BadInputError)
    cfg = _config(path, raw.pop("calibrate", {}))
    if baselines is not None:
        fixed = raw.setdefault("set", {})
        if not isinstance(fixed, dict):
            raise BadInputError(f"{path}: set: must be a table")
        fixed["baselines"] = list(baselines)
    sweep = load_sweep(path, raw=raw, base_drop=("detection",))
    T = _check_members(path, sweep, cfg)
    return Calibration(path=path, name=cfg.name or path.stem, config=cfg, sweep=sweep,
                       sample_time=T)


def _journal_key(member_key: str, cfg: CalibrateConfig) -> str:
    what = {"member": member_key, "rule": cfg.rule.model_dump(), "skip_s": cfg.skip_s,
            "window_s": cfg.window_s}
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]


def _window_maxima(t: np.ndarray, level: np.ndarray, skip_s: float, window_s: float
                   ) -> list[float]:
    T = float(t[1] - t[0])
    n_win = int(np.floor((t.size * T - skip_s) / window_s + 1e-9))
    starts = np.searchsorted(t, skip_s + window_s * np.arange(n_win + 1) - 1e-12)
    return [float(level[a:b].max()) for a, b in itertools.pairwise(starts) if b > a]


def calibration_member(scenario, rule: dict, skip_s: float, window_s: float) -> dict:
    """Run one fault-free member; per estimator and fault, its window maxima.

    Returns ``{"maxima": {est: {fault: [m_1, ...]}}, "seconds": used seconds, "failure":
    None, "cpu_s": the worker's CPU time, "settings": each baseline's settings and their
    source}`` or, when the run breaks or an estimate is not finite, ``{"failure": reason}``.
    """
    from testbed.diagnosis.detection import persistent_level, statistic
    from testbed.sweep.worker import run_cached

    cpu0 = time.process_time()
    try:
        result = run_cached(scenario)
    except (RunFailedError, ValueError, ArithmeticError) as exc:
        return {"failure": f"the run failed: {' '.join(str(exc).split())}"}
    record = result.record
    settings = {name: {"source": e.settings_source or "scenario", "settings": e.settings}
                for name, e in (result.summary.estimators or {}).items()
                if e.settings is not None}
    t = record.t
    k_arm = int(np.searchsorted(t, skip_s - 1e-12))
    estimates = {"ts": record.f_est, **{n: f for n, (_z, f) in record.baselines.items()}}
    maxima: dict[str, dict[str, list[float]]] = {}
    for est, f_est in estimates.items():
        if not np.all(np.isfinite(f_est[k_arm:])):
            return {"failure": f"estimator {est}: a non-finite fault estimate"}
        maxima[est] = {}
        for j, fault in enumerate(record.fault_names):
            s = statistic(f_est[:, j], kind=rule["statistic"], k_arm=k_arm,
                          drift=rule["cusum_drift"].get(fault))
            level = persistent_level(s, rule["persistence"])
            maxima[est][fault] = _window_maxima(t, level, skip_s, window_s)
    n = len(next(iter(next(iter(maxima.values())).values())))
    return {"maxima": maxima, "seconds": n * window_s, "failure": None,
            "cpu_s": time.process_time() - cpu0, "settings": settings}


def display_path(path: Path) -> str:
    """``path`` relative to the repository when inside it (portable provenance)."""
    try:
        return str(Path(path).resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


def _fit_all(cal: Calibration, results: dict[int, dict]) -> tuple[dict, dict]:
    from testbed.benchmark.extreme import fit_threshold, per_window_probability

    cfg = cal.config
    p = per_window_probability(cfg.target_false_alarms_per_hour, cfg.window_s)
    pooled: dict[str, dict[str, list[float]]] = {}
    for index in sorted(results):
        for est, per_fault in results[index]["maxima"].items():
            for fault, values in per_fault.items():
                pooled.setdefault(est, {}).setdefault(fault, []).extend(values)
    thresholds, fits = {}, {}
    for est, per_fault in pooled.items():
        thresholds[est], fits[est] = {}, {}
        for fault, values in per_fault.items():
            try:
                tau, info = fit_threshold(values, p, cfg.method)
            except ValueError as exc:
                raise BadInputError(f"{cal.path}: calibrate.method: {est} {fault}: {exc}"
                                    ) from None
            thresholds[est][fault], fits[est][fault] = tau, info
    return thresholds, fits


def calibrate(cal: Calibration, out: Path, work_dir: Path, *, executor: str = "local",
              workers: int | None = None, address: str | None = None,
              progress: bool = True) -> ThresholdsFile:
    """Run the members (resumable in ``work_dir``), fit, write the thresholds file ``out``.

    Raises
    ------
    RunFailedError
        A member's run broke or an estimator's estimate was not finite (no file written).
    """
    from testbed.benchmark.jobs import run_members
    from testbed.toml_out import dumps, write_atomic

    cfg = cal.config
    keys = {m.index: _journal_key(m.key, cfg) for m in cal.sweep.members}
    args = (cfg.rule.model_dump(), cfg.skip_s, cfg.window_s)
    results = run_members(list(cal.sweep.members), keys, calibration_member, args, work_dir,
                          executor=executor, workers=workers, address=address,
                          progress=progress, desc="calibrate")
    failed = {i: r["failure"] for i, r in results.items() if r.get("failure")}
    if failed:
        i = min(failed)
        raise RunFailedError(f"{cal.path}: member {i} "
                             f"({cal.sweep.members[i].label()}): {failed[i]}")
    thresholds, fits = _fit_all(cal, results)
    seconds = sum(r["seconds"] for r in results.values())
    provenance = {
        "calibration_file": display_path(cal.path),
        "base_scenario": display_path(cal.sweep.base_path),
        "members": len(cal.sweep.members), "method": cfg.method,
        "target_false_alarms_per_hour": cfg.target_false_alarms_per_hour,
        "window_s": cfg.window_s, "skip_s": cfg.skip_s,
        "windows": int(next(iter(next(iter(fits.values())).values()))["n"]),
        "fault_free_hours": seconds / 3600.0,
        "cpu_s": round(sum(r.get("cpu_s", 0.0) for r in results.values()), 1),
        # the settings the thresholds belong to (recalibrate when the defaults change);
        # a shipped file's source is package-relative already (presets.source_name)
        "estimator_settings": dict(results[min(results)].get("settings", {})),
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        "fit": fits,
    }
    data = {"rule": cfg.rule.model_dump(), "conditions": {"sample_time_s": cal.sample_time},
            "thresholds": thresholds, "provenance": provenance}
    checked = ThresholdsFile.model_validate(data)
    write_atomic(out, dumps(data, header=f"Detection thresholds written by testbed calibrate "
                                         f"{display_path(cal.path)}\n(docs/diagnosis.md); "
                                         "re-run it rather than editing by hand."))
    return checked
