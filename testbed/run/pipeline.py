"""The closed loop: MuJoCo plant, faults, sampling, the observer, and the run summary.

A run is a pipeline: :func:`build` the plant and the observer's model, :func:`design_observer`,
:func:`simulate` the plant with its sensors, :func:`estimate` with the observer on what the
sensors delivered, :func:`evaluate` the metrics, :func:`verdict`, and summarise.

The steps live in :mod:`testbed.run.build` and :mod:`testbed.run.simulate`; step 5 (every
estimator, the T-S observer among them) goes through :mod:`testbed.estimators.registry`.
The simulation runs in a thread of its own (:class:`~testbed.run.simulate.Simulation`)
while the design and its certificate, which need only the observer's model, are solved:
MuJoCo steps without the GIL, so the two overlap on a second core.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from observer import SynthesisResult, augmented_model
from observer.certify import Certificate
from observer.decomposition import AugmentedModel
from observer.model import DescriptorTSModel
from testbed.plant.perturb import plant_parameters, relative_mismatch
from testbed.plant.trace import PlantTrace
from testbed.robot.certificates import (
    region_check,
)
from testbed.robot.parameters import STATE_NAMES, STATE_UNITS
from testbed.robot.premise import (
    sector_ok,
    sector_weights,
)
from testbed.run.build import Built, build, certify_design, design_observer
from testbed.run.control_run import ControlSummary, control_runs, with_control
from testbed.run.detect import detect_run
from testbed.run.estimate import estimate, estimator_settings
from testbed.run.metrics import estimators_metrics, judge
from testbed.run.record import RunRecord
from testbed.run.simulate import Simulation
from testbed.run.summary import (
    CertificateSummary,
    EstimatorSummary,
    FaultEvent,
    ModelSummary,
    ObserverSettings,
    PlantSummary,
    RunSummary,
    SignalMetrics,
    SynthesisSummary,
    Timing,
    plant_matches_model,
)
from testbed.scenario import REPO_ROOT, Scenario

__all__ = ["RunResult", "estimate", "run_scenario", "verdict", "x1_names"]


FAULT_UNITS = {"fa": "V", "fs": "rad"}
FAULT_CHANNELS = {"fa": "actuator", "fs": "sensor"}


@dataclass
class RunResult:
    """A finished run: the record, the summary (``summary.json``) and the synthesis."""

    record: RunRecord
    summary: RunSummary
    synthesis: SynthesisResult
    certificate: Certificate | None = None


def _record(scenario: Scenario, aug: AugmentedModel, trace: PlantTrace, x1, x2, y_hat, mu
            ) -> RunRecord:
    fault_names = scenario.fault_names
    return RunRecord(
        t=trace.t,
        u=trace.u,
        z_true=trace.z_true,
        z_est=np.concatenate([x1[:, : aug.r], x2], axis=1),
        f_true=trace.f_true,
        f_est=x1[:, aug.r :],
        y=trace.y,
        y_est=y_hat,
        mu_true=sector_weights(trace.z_true[:, 1], scenario.model.sector_rad),
        mu_est=mu,
        qpos=trace.qpos,
        state_names=STATE_NAMES,
        state_units=STATE_UNITS,
        fault_names=fault_names,
        fault_units=tuple(FAULT_UNITS[f] for f in fault_names),
        output_names=tuple(scenario.sampling.outputs),
        input_names=("u",),
        windows=trace.faults.windows,
        fault_channels=tuple(FAULT_CHANNELS[f] for f in fault_names),
    )


@dataclass(frozen=True)
class Verdict:
    """Pass or fail of a run, and the one reason that is reported first."""

    passed: bool
    in_sector: bool
    in_region: bool
    covered: bool | None
    thl_max: float
    failure: str | None

    def certified_region_ok(self, method: str) -> bool | None:
        """Lipschitz: the plant stayed in its region; otherwise the mean-value certificate
        covers the run (None without a certificate)."""
        return self.in_region if method == "lipschitz" else self.covered


def _uncovered_reason(certificate: CertificateSummary | None) -> str:
    if certificate is None:
        return ("bounds.require_certified_region: no mean-value certificate for this model "
                "(it needs the Euler rules, affine in sin thl)")
    if not certificate.certified:
        return (f"bounds.require_certified_region: the gains are not certified on |thl| <= "
                f"{certificate.region_rad:.3f} rad: {certificate.reason}")
    return (f"the plant or the estimate left the certified region |thl| <= "
            f"{certificate.region_rad:.3f} rad at t = {certificate.left_region_at_s:.3f} s")


def verdict(scenario: Scenario, synthesis: SynthesisResult, metrics: dict, record: RunRecord,
            warnings: list[str], certificate: CertificateSummary | None = None) -> Verdict:
    """A run passes when an observer exists, every bound holds, the link stayed in the
    sector ``|thl| <= model.sector_rad`` (unless the scenario waives it), in the lipschitz
    certificate's region for that method, in the mean-value certificate's region when the
    scenario asks (``bounds.require_certified_region``), and MuJoCo raised no warning."""
    thl_max = float(np.max(np.abs(record.z_true[:, 1])))
    in_sector = sector_ok(record.z_true[:, 1], scenario.model.sector_rad)
    bound = scenario.observer.link_angle_bound_rad
    in_region = synthesis.method != "lipschitz" or thl_max <= bound
    covered = None if certificate is None else bool(
        certificate.certified and certificate.left_region_at_s is None)
    need_cover = scenario.bounds.require_certified_region
    passed = (synthesis.feasible and metrics["pass"]
              and (in_sector or not scenario.bounds.require_sector)
              and in_region and (covered or not need_cover) and not warnings)
    failure = None
    if not synthesis.feasible:
        failure = f"no observer: synthesis infeasible: {synthesis.reason}"
    elif not in_region:
        failure = (f"the link angle left the lipschitz certificate's region |thl| <= "
                   f"{bound} rad (max {thl_max:.3f} rad)")
    elif need_cover and not covered:
        failure = _uncovered_reason(certificate)
    elif not in_sector and scenario.bounds.require_sector:
        failure = (f"the link angle left the sector |thl| <= {scenario.model.sector_text} "
                   f"(max {thl_max:.3f} rad): the T-S model is not valid there")
    elif warnings:
        failure = f"the simulation is not trustworthy: MuJoCo warned {'; '.join(warnings)}"
    return Verdict(passed=bool(passed), in_sector=bool(in_sector), in_region=bool(in_region),
                   covered=covered, thl_max=thl_max, failure=failure)


def _design(scenario: Scenario, built: Built, aug: AugmentedModel,
            synthesis: SynthesisResult | None, certificate: Certificate | None,
            simulation: Simulation | None, entry: float
            ) -> tuple[SynthesisResult, Certificate | None, float]:
    """The gains and their certificate (unless given), while ``simulation`` runs, and the
    seconds from ``entry`` to the gains; on an error the simulation is finished first."""
    try:
        if synthesis is None:
            synthesis = design_observer(scenario, built.model, aug=aug, params=built.params)
        synthesis_s = time.perf_counter() - entry
        if certificate is None:
            certificate = certify_design(scenario, aug, synthesis)
    except Exception:
        if simulation is not None:
            simulation.wait()
        raise
    return synthesis, certificate, synthesis_s


def _judged_metrics(scenario: Scenario, estimators: dict, record: RunRecord) -> dict:
    """The bounds on ``bounds.judge``'s metrics; a judged baseline that broke fails."""
    judged = estimators.get(scenario.bounds.judge)
    return ({"faults": [], "signals": {}, "pass": False} if judged is None
            else judge(judged, scenario.bounds, record.state_names))


def _plant_model_certificate(scenario: Scenario, built: Built, certificate, record: RunRecord):
    """The summary's ``plant``, ``model`` and ``certificate`` sections of a run."""
    plant = _plant_summary(scenario, built)
    model = _model_summary(scenario, built, plant.parameters)
    return plant, model, _certificate_summary(
        scenario, certificate, record, plant_matches_model=plant_matches_model(plant, model))

def run_scenario(scenario: Scenario, *, progress: bool = False, built: Built | None = None,
                 synthesis: SynthesisResult | None = None,
                 certificate: Certificate | None = None,
                 paper_theorem: SynthesisResult | None = None,
                 trace: PlantTrace | None = None, simulation: Simulation | None = None
                 ) -> RunResult:
    """Run a scenario end to end and evaluate it against its bounds.

    Parameters
    ----------
    scenario : Scenario
    progress : bool
        Print a progress line on stderr.
    built : Built, optional
        :func:`build` already done by the caller (the CLI validates first).
    synthesis : SynthesisResult, optional
        Gains already designed for this scenario's nominal model and observer settings
        (a sweep designs once per distinct model); default: :func:`design_observer`.
    certificate : Certificate, optional
        :func:`certify_design` of ``synthesis``, when the caller already has it.
    paper_theorem : SynthesisResult, optional
        :func:`paper_theorem_check`, reported in the summary when given.
    trace : PlantTrace, optional
        :func:`simulate` of this scenario already done (``testbed tune`` scores many
        estimator settings on one simulated member); default: simulated here. Not used
        with ``[control]``: the closed loop on the estimates simulates the plant itself.
    simulation : Simulation, optional
        This scenario's on ``built.plant``, started by ``testbed run`` before its heavy imports.

    Returns
    -------
    RunResult
        ``summary`` is deterministic for a given scenario and seed except the wall-clock
        fields (``timing`` and the synthesis ``*_time_s``).
    """
    entry = time.perf_counter()  # the synthesis' clock; the run's from the physics' start
    wall0 = entry if simulation is None else simulation.started_at
    if built is None:
        built = build(scenario)
    # open loop: the plant steps beside the design; a controller needs the gains first
    if simulation is None and scenario.control is None and trace is None:
        simulation = Simulation(scenario, built.plant, progress=progress)
    aug = augmented_model(built.model)
    synthesis, certificate, synthesis_s = _design(scenario, built, aug, synthesis, certificate,
                                                  simulation, entry)
    control = None if scenario.control is None else control_runs(scenario, built, synthesis)
    if control is not None:  # the closed loop on the estimates simulates the plant itself
        trace = control.trace
    elif simulation is not None:  # else the caller's trace
        trace = simulation.trace()
    est = estimate(scenario, built, aug, synthesis, trace)
    record = _record(scenario, aug, trace, est.x1, est.x2, est.y_hat, est.weights)
    estimators = estimators_metrics(record, scenario.bounds, est.baselines,
                                    ts_cost_per_sample_us=est.cost_per_sample_us)
    metrics = _judged_metrics(scenario, estimators, record)
    plant, model, cert = _plant_model_certificate(scenario, built, certificate, record)
    result = verdict(scenario, synthesis, metrics, record, trace.warnings, cert)
    if est.failures:  # a broken baseline fails the run, after every other estimator ran
        result = replace(result, passed=False,
                         failure=result.failure or "; ".join(est.failures.values()))
    result = with_control(result, control)
    detection = detect_run(scenario, record, est.baselines) if scenario.detection else None
    if detection is not None:  # step 7: alarms (testbed.run.detect)
        estimators, result = detection.apply(estimators, result, record)
    sections = _Sections(plant=plant, model=model, certificate=cert,
                         control=None if control is None else control.summary, estimators={
        name: EstimatorSummary.from_dict(m | estimator_settings(name, est, built),
                                         source=f"estimators.{name}")
        for name, m in estimators.items()})
    timing = Timing(wall_s=time.perf_counter() - wall0, simulate_s=trace.simulate_s,
                    synthesis_s=synthesis_s)
    summary = _summary(scenario, built, synthesis, paper_theorem, metrics, record, result,
                       trace.warnings, timing, sections)
    summary.estimator_failures = est.failures or None
    summary.detection = None if detection is None else detection.settings
    record.baselines = {name: (tr.z_est, tr.f_est) for name, tr in est.baselines.items()}
    record.control = {} if control is None else control.signals
    record.meta = {
        "scenario": scenario.name,
        "scenario_file": _display_path(scenario.path),
        "mjcf": _display_path(scenario.mjcf_path()),
        "method": synthesis.method,
        "beta": synthesis.beta,
        "gains": None if synthesis.gains is None else synthesis.gains.tolist(),
        "pass": result.passed,
        "seed": scenario.seed,
    }
    return RunResult(record=record, summary=summary, synthesis=synthesis,
                     certificate=certificate)


@dataclass(frozen=True)
class _Sections:
    """The summary's sections about the plant, the model, the proof and the estimators."""

    plant: PlantSummary
    model: ModelSummary
    certificate: CertificateSummary | None
    estimators: dict[str, EstimatorSummary]
    control: ControlSummary | None = None


def _summary(scenario: Scenario, built: Built, synthesis: SynthesisResult,
             paper_theorem: SynthesisResult | None, metrics: dict, record: RunRecord,
             result: Verdict, warnings: list[str], timing: Timing, sections: _Sections
             ) -> RunSummary:
    """The run's :class:`~testbed.run.summary.RunSummary` (``summary.json``)."""
    rows, outputs = x1_names(built.model), list(scenario.sampling.outputs)
    return RunSummary(
        scenario=scenario.name,
        scenario_file=_display_path(scenario.path),
        description=scenario.description,
        expect=scenario.expect,
        passed=result.passed,
        seed=scenario.seed,
        synthesis=SynthesisSummary.from_result(synthesis, rows, outputs),
        paper_theorem=None if paper_theorem is None
        else SynthesisSummary.from_result(paper_theorem, rows, outputs),
        faults=[FaultEvent.from_dict(f) for f in metrics["faults"]],
        signals={k: SignalMetrics.from_dict(v) for k, v in metrics["signals"].items()},
        sector_ok=result.in_sector,
        max_abs_link_angle=result.thl_max,
        certified_region_ok=result.certified_region_ok(synthesis.method),
        max_premise_mismatch=float(np.nanmax(np.abs(record.mu_true - record.mu_est)))
        if synthesis.feasible else None,
        mujoco_warnings=warnings,
        plant=sections.plant,
        model=sections.model,
        observer=_observer_settings(scenario),
        samples=scenario.n_samples,
        sample_time_s=scenario.sampling.sample_time_s,
        estimators=sections.estimators,
        certificate=sections.certificate,
        control=sections.control,
        judged_by=None if scenario.bounds.judge == "ts" else scenario.bounds.judge,
        timing=timing,
        failure=result.failure,
    )


def _certificate_summary(scenario: Scenario, certificate: Certificate | None,
                         record: RunRecord, *, plant_matches_model: bool
                         ) -> CertificateSummary | None:
    """The certificate of the gains, and whether this run stayed where it holds."""
    if certificate is None:
        return None
    region, after = scenario.observer.region_rad, scenario.bounds.transient_s
    link = record.state_names.index("link_angle")
    check = region_check(record.t, record.z_true[:, link], record.z_est[:, link],
                         region_rad=region, after_s=after)
    return CertificateSummary(kind="meanvalue", region_rad=region,
                              certified=certificate.certified,
                              decay=certificate.decay if certificate.certified else None,
                              reason=certificate.reason, after_s=after,
                              left_region_at_s=check["left_region_at_s"],
                              plant_matches_model=plant_matches_model)


def _observer_settings(scenario: Scenario) -> ObserverSettings:
    """The ``[observer]`` table as run (``robust_scale`` left out when empty, the tables of
    ``separation`` and ``kalman_gains`` unless the method is theirs)."""
    d = scenario.observer.model_dump()
    d["robust_scale"] = {k: list(v) for k, v in d["robust_scale"].items()} or None
    for own in ("separation", "kalman_gains"):
        d[own] = d[own] if scenario.observer.method == own else None
    return ObserverSettings.from_dict(d, source="observer")


def _plant_summary(scenario: Scenario, built: Built) -> PlantSummary:
    """What MuJoCo simulates, read back from the compiled (perturbed) plant."""
    read_back = plant_parameters(built.plant.model)
    perturb = scenario.plant.perturb
    return PlantSummary(
        mjcf=_display_path(scenario.mjcf_path()),
        integrator=scenario.plant.integrator,
        timestep_s=scenario.plant.timestep_s,
        parameters=read_back["parameters"],
        unmodelled=read_back["unmodelled"],
        perturb=None if perturb.is_nominal else perturb.model_dump(),
    )


def _model_summary(scenario: Scenario, built: Built, plant: dict[str, float]) -> ModelSummary:
    """What the observer was designed on (its sector when narrow), and how far the plant
    (``plant``: its parameters as read back) is from it."""
    return ModelSummary(
        mjcf=_display_path(scenario.model_mjcf_path()),
        discretisation=scenario.observer.discretisation,
        parameters=built.params.to_dict(),
        mismatch=relative_mismatch(plant, built.params),
        sector_rad=scenario.model.narrow_sector_rad,
    )


def _display_path(path) -> str:
    """A path relative to the repository when inside it (portable summaries)."""
    p = Path(path).resolve()
    try:
        return str(p.relative_to(REPO_ROOT))
    except ValueError:
        return str(p)


def x1_names(model: DescriptorTSModel) -> list[str]:
    """Names of the augmented state ``X1 = [z1..z_r, faults]`` (the gains' row order)."""
    return [*model.state_names[: model.r], *model.fault_names]
