"""Typed run summaries for synthetic records (no MuJoCo, no solver), built field by field.

:func:`make_run_summary` gives a :class:`~testbed.run.summary.RunSummary` that matches a
:class:`~testbed.run.record.RunRecord` from ``conftest_helpers.make_record``: one settled
event per window edge, one metric per state and fault. The values are invented but of
the right types, so ``summary.to_json()`` is a valid ``summary.json``.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from testbed.run.record import RunRecord
from testbed.run.summary import (
    FaultEvent,
    ObserverSettings,
    PlantSummary,
    RunSummary,
    SignalMetrics,
    SynthesisSummary,
    Timing,
)

__all__ = ["make_run_summary", "make_synthesis", "replace_event", "with_channels",
           "write_typed_run_dir"]

PAPER_REASON = "diagonal block of u_k is positive semidefinite"


def make_synthesis(method: str = "decay", beta: float = 0.9, *, feasible: bool = True,
                   rows: int = 6, columns: int = 3) -> SynthesisSummary:
    """A synthesis section; infeasible ones have no gains and a reason."""
    gains = [[[0.1 * (j + 1)] * columns for _ in range(rows)] for j in range(2)]
    return SynthesisSummary(
        method=method, beta=beta, margin=1e-4, relaxation="none", feasible=feasible,
        status="optimal" if feasible else "infeasible", solver="CLARABEL",
        reason=None if feasible else PAPER_REASON,
        gains=gains if feasible else None,
        achieved_decay=beta - 0.01 if feasible else None,
        psi_radii=[[beta - 0.01] * 2] * 2 if feasible else None,
        max_block_eigenvalue=-1.2e-6 if feasible else 0.26,
        worst_block=[1, 1, 1] if feasible else None,
        condition_number=4.1e4 if feasible else None,
        kappa=None, ultimate_bound_gain=None, lipschitz_constant=None,
        n_blocks=4, block_size=12, n_variables=57,
        build_time_s=0.01, compile_time_s=0.01, solve_time_s=0.8 if feasible else 0.3,
        findings=[] if feasible else [PAPER_REASON],
        gain_rows=[f"x{i}" for i in range(rows)], gain_columns=[f"y{i}" for i in range(columns)],
    )


def _events(record: RunRecord, settle_s: float, band_rel: float) -> list[FaultEvent]:
    events = []
    for w in record.windows:
        for event, time_s in (("onset", w.onset_s), ("end", w.end_s)):
            events.append(FaultEvent(
                name=w.name, kind=w.kind, event=event, onset_s=time_s, magnitude=w.magnitude,
                band=band_rel * abs(w.magnitude), settle_time_s=settle_s, settle_bound_s=0.6,
                passed=True,
            ))
    return events


def make_run_summary(record: RunRecord, *, method: str = "decay", beta: float = 0.9,
                     settle_s: float = 0.24, band_rel: float = 0.05) -> RunSummary:
    """A passing run's summary for ``record`` (every event settles in ``settle_s``)."""
    names = record.state_names + record.fault_names
    signals = {name: SignalMetrics(rmse=1e-3 * (i + 1),
                                   max_abs_error_after_settling=3e-3 * (i + 1),
                                   mean_error_after_settling=1e-3,
                                   bound=0.05, passed=True)
               for i, name in enumerate(names)}
    return RunSummary(
        scenario=record.meta.get("scenario", "synthetic"),
        scenario_file=record.meta.get("scenario_file", "scenarios/synthetic.toml"),
        description="synthetic run", expect="pass", passed=True, seed=0,
        synthesis=make_synthesis(method, beta),
        paper_theorem=make_synthesis("paper", 0.5, feasible=False),
        faults=_events(record, settle_s, band_rel), signals=signals, sector_ok=True,
        max_abs_link_angle=0.25, certified_region_ok=None, max_premise_mismatch=0.1,
        mujoco_warnings=[],
        plant=PlantSummary(mjcf="mjcf/flexible_joint_robot.xml", integrator="RK4",
                           timestep_s=0.001, parameters={"stiffness": 0.18}),
        model=None,
        observer=ObserverSettings(method=method, beta=beta, region_rad=None,
                                  link_angle_bound_rad=0.02,
                                  relaxation="none", margin=1e-4, discretisation="euler",
                                  premise="estimate", initial_estimate=None),
        samples=record.n_samples, sample_time_s=float(record.t[1] - record.t[0]),
        estimators=None,
        certificate=None,
        judged_by=None,
        timing=Timing(wall_s=3.2, simulate_s=1.1, synthesis_s=0.8),
    )


def write_typed_run_dir(directory: Path, record: RunRecord, summary: RunSummary | dict
                        ) -> Path:
    """Write ``record.npz`` and ``summary.json`` (typed or a raw dict) into ``directory``."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    record.save_npz(directory / "record.npz")
    text = summary.to_json() if isinstance(summary, RunSummary) else json.dumps(summary)
    (directory / "summary.json").write_text(text)
    return directory


def replace_event(summary: RunSummary, index: int, **changes) -> RunSummary:
    """``summary`` with fault event ``index`` changed."""
    faults = list(summary.faults)
    faults[index] = dataclasses.replace(faults[index], **changes)
    return dataclasses.replace(summary, faults=faults)


def with_channels(record: RunRecord) -> RunRecord:
    """``make_record``'s faults are the actuator's (``fa``) then the sensor's (``fs``)."""
    channels = {"fa": "actuator", "fs": "sensor"}
    return dataclasses.replace(record,
                               fault_channels=tuple(channels[n] for n in record.fault_names))
