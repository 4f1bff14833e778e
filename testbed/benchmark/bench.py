"""``testbed benchmark``: every estimator on the held-out test set, with calibrated thresholds.

1. **Calibrate** every estimator of the benchmark (the shipped ones and the user's, given
   by ``--estimators``) on the calibration file's fault-free members
   (``scenarios/calibration/benchmark.toml``: the design conditions, never the test set's),
   writing ``<out>/thresholds.toml`` (:mod:`testbed.benchmark.calibrate`).
2. **Run** every member of the test set (``scenarios/benchmark/faults_test.toml``) with
   those thresholds on the sweep executors, each member's scores appended to
   ``<out>/test/rows.jsonl`` as it finishes: an interrupted benchmark resumes.
3. **Rank**: ``leaderboard.md``, ``leaderboard.parquet`` and ``plots/``
   (:mod:`testbed.benchmark.leaderboard`).

Both steps are resumable; a test member's journal key is its sweep key and the digest of
the thresholds (rule, sample time, values), so new thresholds rerun the test members.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

from testbed.benchmark.calibrate import Calibration, calibrate, display_path, load_calibration
from testbed.errors import BadInputError, RunFailedError
from testbed.scenario import SCENARIO_DIR, read_scenario_data
from testbed.sweep.spec import Sweep, load_sweep

__all__ = ["DEFAULT_CALIBRATION", "DEFAULT_TEST", "Benchmark", "benchmark_member",
           "load_benchmark", "run_benchmark"]

DEFAULT_TEST = SCENARIO_DIR / "benchmark" / "faults_test.toml"
DEFAULT_CALIBRATION = SCENARIO_DIR / "calibration" / "benchmark.toml"


@dataclass(frozen=True)
class Benchmark:
    """A loaded benchmark: the calibration and the test set, every member validated."""

    test_path: Path
    calibration: Calibration
    test: Sweep
    estimators: tuple[str, ...] | None


def load_test_set(path: Path, *, thresholds: Path | None = None,
                  estimators: tuple[str, ...] | None = None) -> Sweep:
    """The test sweep with every member's ``detection.thresholds`` (and, when given,
    ``baselines``) replaced and its ``detection.threshold`` overrides removed (the
    benchmark scores calibrated thresholds); every member must have ``[detection]``."""
    raw = read_scenario_data(path, BadInputError)
    fixed = raw.setdefault("set", {})
    if not isinstance(fixed, dict):
        raise BadInputError(f"{path}: set: must be a table")
    if thresholds is not None:  # the calibrated file, and no scenario's own override
        fixed["detection.thresholds"] = str(thresholds)
        fixed["detection.threshold"] = {}
    if estimators is not None:
        fixed["baselines"] = list(estimators)
    sweep = load_sweep(path, raw=raw)
    for m in sweep.members:
        if m.scenario.detection is None:
            raise BadInputError(f"{path}: detection: member {m.index} ({m.label()}) has no "
                                "[detection]; the benchmark scores alarms")
    return sweep


def load_benchmark(test_path: Path = DEFAULT_TEST, calibration_path: Path = DEFAULT_CALIBRATION,
                   estimators: tuple[str, ...] | None = None) -> Benchmark:
    """Read and check the calibration and the test set before anything runs.

    Raises
    ------
    BadInputError
        Anything the calibration or the sweep loader refuses; a test member without
        ``[detection]``, with another rule or sample time than the calibration's.
    """
    cal = load_calibration(calibration_path, baselines=estimators)
    test = load_test_set(test_path, estimators=estimators)
    for m in test.members:
        det = m.scenario.detection
        if det.rule != cal.config.rule:
            raise BadInputError(f"{test_path}: detection: member {m.index} has another rule "
                                f"than the calibration {calibration_path}")
        if m.scenario.sampling.sample_time_s != cal.sample_time:
            raise BadInputError(f"{test_path}: sampling.sample_time_s: member {m.index} "
                                f"samples at {m.scenario.sampling.sample_time_s:g} s, the "
                                f"calibration at {cal.sample_time:g} s")
    return Benchmark(test_path=Path(test_path), calibration=cal, test=test,
                     estimators=estimators)


def _cross_peak(events: list[dict], fault: str) -> float | None:
    peaks = [e["peak_error"].get(fault) for e in events if e["name"] != fault]
    peaks = [p for p in peaks if p is not None]
    return max(peaks) if peaks else None


def _slowest_defined(events: list[dict]) -> float | None:
    """The slowest settle over the events that have a band (a gain, stuck or noise fault's
    band is only ``band_abs``, 0 here: no settle is defined for them); ``inf`` when one of
    them never settled, None when none has a band."""
    settles = [e["settle_time_s"] for e in events if e["band"] > 0]
    if not settles:
        return None
    return math.inf if any(x is None for x in settles) else max(settles)


def benchmark_member(scenario) -> dict:
    """Run one test member; its fault events and every estimator's scores (JSON)."""
    from testbed.sweep.worker import run_cached

    cpu0 = time.process_time()
    try:
        summary = run_cached(scenario).summary.to_dict()
    except (RunFailedError, ValueError, ArithmeticError) as exc:
        return {"failure": f"the run failed: {' '.join(str(exc).split())}"}
    names = list(scenario.fault_names)
    out: dict = {"failure": None, "estimators": {}, "wall_s": summary["timing"]["wall_s"],
                 "cpu_s": time.process_time() - cpu0,
                 "last_sample_s": (scenario.n_samples - 1) * scenario.sampling.sample_time_s}
    for name, e in summary["estimators"].items():
        d = e["detection"]
        out["events"] = [{k: ev[k] for k in ("name", "kind", "onset_s", "end_s")}
                         for ev in d["events"]]
        out["fault_free_s"] = d["fault_free_s"]
        out["estimators"][name] = {
            "missed": d["missed"], "false_alarms": d["false_alarms"],
            "delay_s": [ev["delay_s"] for ev in d["events"]],
            "isolated": [ev["isolated"] for ev in d["events"]],
            "isolation_delay_s": [ev["isolation_delay_s"] for ev in d["events"]],
            "clear_s": [ev["clear_s"] for ev in d["events"]],
            "slowest_settle_s": _slowest_defined(e["events"]),
            "steady": {f: e["signals"][f]["max_abs_error_after_settling"] for f in names},
            "cross_peak": {f: _cross_peak(e["events"], f) for f in names},
            "cost_per_sample_us": e["cost_per_sample_us"],
        }
    return out


def _digest(file) -> str:
    """What the test members' scores depend on in a thresholds file: its rule, sample time
    and thresholds (not its provenance, whose date changes with every calibration)."""
    what = file.model_dump(include={"rule", "conditions", "thresholds"})
    return hashlib.sha256(json.dumps(what, sort_keys=True).encode()).hexdigest()[:16]


def run_benchmark(bm: Benchmark, out: Path, *, executor: str = "local",
                  workers: int | None = None, address: str | None = None,
                  progress: bool = True) -> dict:
    """Calibrate, run the test set, write the leaderboard; returns its tables.

    Raises
    ------
    RunFailedError
        A calibration member broke, or a test member's run did.
    """
    from testbed.benchmark.jobs import run_members
    from testbed.benchmark.leaderboard import write_leaderboard

    options = {"executor": executor, "workers": workers, "address": address,
               "progress": progress}
    thresholds = (out / "thresholds.toml").resolve()
    file = calibrate(bm.calibration, thresholds, out / "calibration", **options)
    test = load_test_set(bm.test_path, thresholds=thresholds, estimators=bm.estimators)
    digest = _digest(file)
    keys = {m.index: hashlib.sha256(f"{m.key}:{digest}".encode()).hexdigest()[:16]
            for m in test.members}
    results = run_members(list(test.members), keys, benchmark_member, (), out / "test",
                          desc="benchmark", **options)
    failed = [i for i, r in results.items() if r.get("failure")]
    if failed:
        m = test.members[failed[0]]
        raise RunFailedError(f"{bm.test_path}: member {m.index} ({m.label()}): "
                             f"{results[failed[0]]['failure']}")
    meta = {"test_set": display_path(bm.test_path),
            "calibration": display_path(bm.calibration.path), "members": len(test.members),
            "cpu_s": {"calibration": file.provenance.get("cpu_s"),
                      "test": round(sum(r.get("cpu_s", 0.0) for r in results.values()), 1)}}
    return write_leaderboard(test, results, out, meta)
