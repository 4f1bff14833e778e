"""The closed loop: MuJoCo plant, faults, sampling, the observer, and the run summary.

A run is a pipeline: :func:`build` the plant and the observer's model, :func:`design_observer`,
:func:`simulate` the plant with its sensors, :func:`estimate` with the observer on what the
sensors delivered, :func:`evaluate` the metrics, :func:`verdict`, and summarise.

One sample ``k`` (time ``t_k = k T``) of :func:`simulate` does, in this order:

1. read the plant's angles and velocities at ``t_k`` and draw this sample's noise;
2. compute ``u_k`` (open loop, or the PD law on the *measured* motor angle);
3. apply ``u_k + fa_k`` to the motor (``Fa = B``) and read the descriptor state ``z_k``
   (the accelerations belong to ``u_k``, as in the algebraic rows of eq. 43);
4. form ``y_k = C z_k + Fs fs_k + noise``, quantise, drop (NaN) with the scenario's
   probability, or freeze the faulty channel for a stuck sensor (:class:`SensorSampler`);
5. one observer step (17) with ``(u_k, y_k)``;
6. advance the physics by ``T / dt`` steps with the input held (zero-order hold).

Step 5 never feeds back into the plant (the PD law uses measurements, not estimates), so
:func:`estimate` runs the observer over the whole record after the physics: the numbers are
those of an interleaved loop, bit for bit.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from observer import FuzzyObserver, SynthesisResult, augmented_model, synthesize
from observer.certify import Certificate, certified_decay
from observer.decomposition import AugmentedModel
from observer.model import DescriptorTSModel
from testbed.baselines import EstimatorTrace, run_baselines
from testbed.errors import BadInputError, PlantModelError
from testbed.metrics import estimators_metrics, judge
from testbed.perturb import SCALED_FIELD, plant_parameters, relative_mismatch
from testbed.plant import FlexibleJointPlant
from testbed.record import RunRecord
from testbed.robot_certificates import (
    mean_value_vertices,
    method_data,
    parameter_box_plant,
    region_check,
)
from testbed.robot_model import (
    STATE_NAMES,
    STATE_UNITS,
    RobotParameters,
    premise_from_estimate,
    premise_mismatch_lipschitz,
    robot_ts_model,
    sector_ok,
    sector_weights,
)
from testbed.scenario import REPO_ROOT, Scenario
from testbed.signals import FaultSchedule, InputSignal, SensorSampler
from testbed.summary import (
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

__all__ = [
    "Built",
    "PlantTrace",
    "RunResult",
    "build",
    "certify_design",
    "design_observer",
    "estimate",
    "model_options",
    "paper_theorem_check",
    "run_scenario",
    "simulate",
    "verdict",
    "x1_names",
]

FAULT_UNITS = {"fa": "V", "fs": "rad"}
FAULT_CHANNELS = {"fa": "actuator", "fs": "sensor"}


@dataclass
class RunResult:
    """A finished run: the record, the summary (``summary.json``) and the synthesis."""

    record: RunRecord
    summary: RunSummary
    synthesis: SynthesisResult
    certificate: Certificate | None = None


@dataclass
class Built:
    """What a run is built from: the MuJoCo plant and the observer's nominal model.

    Attributes
    ----------
    plant : FlexibleJointPlant
        The "true" plant, simulated by MuJoCo.
    params : RobotParameters
        The physical parameters the observer's model was derived from.
    model : DescriptorTSModel
        The observer's T-S descriptor model (eq. 1), from the compiled MJCF.
    """

    plant: FlexibleJointPlant
    params: RobotParameters
    model: DescriptorTSModel


@dataclass
class PlantTrace:
    """What :func:`simulate` produced, one row per sample (see :class:`RunRecord`)."""

    t: np.ndarray
    u: np.ndarray
    z_true: np.ndarray
    y: np.ndarray
    f_true: np.ndarray
    qpos: np.ndarray
    faults: FaultSchedule
    warnings: list[str]
    simulate_s: float
    noise_std: np.ndarray
    quantisation: np.ndarray


def _open_plant(scenario: Scenario) -> FlexibleJointPlant:
    """The MuJoCo plant of ``[plant]``, with its ``[plant.perturb]`` applied."""
    try:
        return FlexibleJointPlant(
            scenario.mjcf_path(),
            integrator=scenario.plant.integrator,
            timestep=scenario.plant.timestep_s,
            perturbation=scenario.plant.perturb,
        )
    except PlantModelError as exc:
        raise PlantModelError(f"{scenario.path}: plant.mjcf: {scenario.mjcf_path()}: "
                              f"{exc}") from None
    except BadInputError as exc:  # a refused perturbation; its message names the field
        raise BadInputError(f"{scenario.path}: {exc}") from None
    except ValueError as exc:  # MuJoCo's XML parser
        raise PlantModelError(f"{scenario.path}: plant.mjcf: {scenario.mjcf_path()}: {exc}") \
            from None


def build(scenario: Scenario, plant: FlexibleJointPlant | None = None) -> Built:
    """The plant and the observer's T-S model, each from its own compiled MJCF.

    The plant is ``[plant].mjcf`` with ``[plant.perturb]`` applied; the observer's nominal
    model is derived from ``[model].mjcf`` (default: the plant's file, compiled afresh and
    never perturbed), which must be of the form the T-S model assumes.

    Raises
    ------
    PlantModelError
        An MJCF cannot be compiled, or the model's is not of the assumed form (one line
        naming the scenario file, the field and the MJCF).
    BadInputError
        A perturbation the plant refuses.
    """
    plant = _open_plant(scenario) if plant is None else plant
    field = "plant.mjcf" if scenario.model.mjcf is None else "model.mjcf"
    try:
        params = RobotParameters.from_mjcf(scenario.model_mjcf_path())
    except PlantModelError as exc:
        raise PlantModelError(f"{scenario.path}: {field}: {exc}") from None
    model = robot_ts_model(params, **model_options(scenario))
    return Built(plant=plant, params=params, model=model)


def model_options(scenario: Scenario) -> dict:
    """The keyword arguments of :func:`robot_ts_model` a scenario asks for (besides the
    parameters): sample time, outputs, fault channels, discretisation."""
    return {"sample_time": scenario.sampling.sample_time_s,
            "outputs": tuple(scenario.sampling.outputs),
            "sensor_fault_output": scenario.sampling.sensor_fault_output,
            "actuator_fault": True,
            "discretisation": scenario.observer.discretisation}


def design_observer(scenario: Scenario, model: DescriptorTSModel, *, method: str | None = None,
                    beta: float | None = None, aug=None,
                    params: RobotParameters | None = None) -> SynthesisResult:
    """Synthesise the gains for the scenario's observer settings (or overrides).

    ``params``: the nominal parameters ``model`` was built from (:attr:`Built.params`),
    needed by method ``robust`` only; read from ``[model].mjcf`` when not given.
    """
    obs = scenario.observer
    aug = augmented_model(model) if aug is None else aug
    method = method or obs.method
    ell = None
    if method == "lipschitz":
        ell = premise_mismatch_lipschitz(aug, obs.link_angle_bound_rad)
    try:
        extra = method_data(aug, method, obs.region_rad)  # meanvalue: the DMVT vertices
    except BadInputError as exc:
        raise BadInputError(f"{scenario.path}: observer.method: {exc}") from None
    if method == "robust":
        if params is None:
            params = RobotParameters.from_mjcf(scenario.model_mjcf_path())
        extra["plant"] = _robust_plant(scenario, params)
    return synthesize(
        aug,
        method=method,
        beta=obs.beta if beta is None else beta,
        margin=obs.margin,
        relaxation=obs.relaxation,
        lipschitz_constant=ell,
        **extra,
    )


def _robust_plant(scenario: Scenario, params: RobotParameters) -> dict[str, np.ndarray]:
    """The plant vertices of ``observer.robust_scale`` around the nominal parameters."""
    ranges = {SCALED_FIELD[k]: v for k, v in scenario.observer.robust_scale.items()}
    return parameter_box_plant(params, ranges, **model_options(scenario))


def certify_design(scenario: Scenario, aug: AugmentedModel, synthesis: SynthesisResult
                   ) -> Certificate | None:
    """The best decay the gains are proven to have on ``observer.region_rad`` with the
    premise from the estimate (mean-value certificate, :mod:`testbed.robot_certificates`).

    None when the model is not of the structure the certificate needs (e.g. ZOH rules, which
    are not affine in ``sin thl``) or there are no gains. It depends on the gains only, so
    a sweep computes it once per synthesis, like the gains.
    """
    if not synthesis.feasible:
        return None
    try:
        vertices = mean_value_vertices(aug, scenario.observer.region_rad)
    except BadInputError:
        return None
    return certified_decay(aug, synthesis.gains, vertices,
                           region=scenario.observer.region_rad, margin=scenario.observer.margin)


def paper_theorem_check(scenario: Scenario, model: DescriptorTSModel, aug=None
                        ) -> SynthesisResult:
    """The paper's Theorem (31) at its stated ``beta = 0.5`` (infeasible: the reasons).

    It does not depend on the run, so it is asked once by the caller (``testbed run``, the
    report), not by every run of a sweep.
    """
    aug = augmented_model(model) if aug is None else aug
    return synthesize(aug, method="paper", beta=0.5, margin=scenario.observer.margin)


def _progress_printer(stream) -> Callable[[float], None]:
    last = [-1]

    def show(frac: float) -> None:
        pct = int(frac * 100)
        if pct // 10 > last[0]:
            last[0] = pct // 10
            stream.write(f"\r  simulating {pct:3d} %")
            stream.flush()
            if pct >= 100:
                stream.write("\n")

    return show


def _input_value(u_sig: InputSignal, sensors: SensorSampler, plant: FlexibleJointPlant,
                 k: int, measured: np.ndarray, delay: int) -> float:
    """Steps 1-2: ``u_k``, from the measurement delivered at ``k`` for a feedback law.

    ``measured[k]`` keeps this sample's (motor angle, velocity) reading; with a
    measurement delay of ``d`` samples the law sees ``measured[k - d]`` (nothing before).
    """
    if not u_sig.closed_loop:
        return u_sig.value(k, 0.0, 0.0)
    measured[k] = sensors.control_measurement(k, plant.motor_angle(), plant.motor_velocity())
    ma, mv = measured[k - delay] if k >= delay else (np.nan, np.nan)
    return u_sig.value(k, ma, mv)


def _delayed(rows: np.ndarray, samples: int) -> np.ndarray:
    """``rows`` delivered ``samples`` later: row ``k`` is ``rows[k - samples]``, NaN before."""
    if samples == 0:
        return rows
    out = np.full_like(rows, np.nan)
    out[samples:] = rows[:-samples]
    return out


def simulate(scenario: Scenario, plant: FlexibleJointPlant, *, progress: bool = False
             ) -> PlantTrace:
    """Steps 1-4 and 6 of every sample: the plant, its input, faults and sensors.

    Parameters
    ----------
    scenario : Scenario
    plant : FlexibleJointPlant
        Reset to the scenario's initial state first.
    progress : bool
        Print a progress line on stderr.
    """
    T = scenario.sampling.sample_time_s
    N = scenario.n_samples
    t = np.arange(N) * T
    steps = scenario.steps_per_sample
    rng = np.random.default_rng(scenario.seed)
    faults = FaultSchedule.from_scenario(scenario, t)
    sensors = SensorSampler(scenario, faults, rng, STATE_NAMES)
    u_sig = InputSignal(scenario.input, t, scenario.horizon_s)
    ic = scenario.plant.initial
    plant.reset(ic.motor_angle, ic.link_angle, ic.motor_velocity, ic.link_velocity)

    z_true = np.empty((N, len(STATE_NAMES)))
    y = np.empty((N, len(sensors.outputs)))
    u = np.empty((N, 1))
    f_true = np.zeros((N, len(scenario.fault_names)))
    qpos = np.empty((N, plant.model.nq))
    perturb = scenario.plant.perturb
    y_delay, u_delay = perturb.measurement_delay_samples, perturb.input_delay_samples
    measured = np.empty((N, 2))
    show = _progress_printer(sys.stderr) if progress else None
    sim0 = time.perf_counter()
    for k in range(N):
        u[k, 0] = _input_value(u_sig, sensors, plant, k, measured, y_delay)   # 1-2
        # 3: the motor receives the input commanded u_delay samples ago (0 before).
        applied = u[k - u_delay, 0] if k >= u_delay else 0.0
        plant.set_input(applied, faults.actuator[k])
        z_true[k] = plant.descriptor_state()
        qpos[k] = plant.qpos()
        y[k], f_true[k] = sensors.sample(k, z_true[k])                        # 4
        plant.advance(steps)                                                  # 6
        if show is not None and (k % 200 == 0 or k == N - 1):
            show((k + 1) / N)
    # The observer is told the commanded u_k and receives y_{k - d}: the delays are
    # unmodelled. f_true stays the fault acting at t_k.
    return PlantTrace(t=t, u=u, z_true=z_true, y=_delayed(y, y_delay), f_true=f_true,
                      qpos=qpos, faults=faults, warnings=plant.check_warnings(),
                      simulate_s=time.perf_counter() - sim0, noise_std=sensors.noise_std,
                      quantisation=sensors.quantisation)


@dataclass
class Estimates:
    """Step 5 over the record: what the T-S observer estimated, and the baselines.

    Attributes
    ----------
    x1, x2, y_hat, weights : the estimate ``X1h_k`` used at sample k, ``X2h_k``, ``yh_k``
        and the rule weights; NaN throughout when the synthesis found no gains.
    cost_per_sample_us : the observer's measured cost (None without an observer).
    baselines : name -> :class:`testbed.baselines.EstimatorTrace`, on the same samples.
    """

    x1: np.ndarray
    x2: np.ndarray
    y_hat: np.ndarray
    weights: np.ndarray
    cost_per_sample_us: float | None
    baselines: dict[str, EstimatorTrace]


def estimate(scenario: Scenario, built: Built, aug: AugmentedModel,
             synthesis: SynthesisResult, trace: PlantTrace) -> Estimates:
    """Step 5 over the record: observer (17) on ``(u_k, y_k)``, then the baselines.

    The baselines are built from the observer's nominal parameters (``[model]``), never
    from the perturbed plant, and see exactly the observer's ``u`` and ``y``.
    """
    baselines = run_baselines(
        scenario.baselines, trace.t, trace.u, trace.y, built.params,
        outputs=scenario.sampling.outputs,
        sensor_fault_output=scenario.sampling.sensor_fault_output,
        noise_std=trace.noise_std, quantisation=trace.quantisation,
        sample_time=scenario.sampling.sample_time_s,
        initial_estimate=scenario.observer.initial_estimate,
    ) if scenario.baselines else {}
    t0 = time.perf_counter()
    x1, x2, y_hat, mu = _observe(scenario, aug, synthesis, trace)
    cost = (time.perf_counter() - t0) / trace.t.size * 1e6 if synthesis.feasible else None
    return Estimates(x1, x2, y_hat, mu, cost, baselines)


def _observe(scenario: Scenario, aug: AugmentedModel, synthesis: SynthesisResult,
             trace: PlantTrace) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Observer (17) over the record: ``X1h``, ``X2h``, ``yh`` and the weights."""
    N = trace.t.size
    if not synthesis.feasible:
        nan = np.full
        return (nan((N, aug.n1), np.nan), nan((N, aug.Mt.shape[1]), np.nan),
                nan((N, aug.p), np.nan), nan((N, aug.q), np.nan))
    observer = FuzzyObserver(aug, synthesis.gains, premise_from_estimate)
    x1_initial = scenario.observer.initial_estimate
    # measured premise: weights from the true link angle, projected onto the convex set
    # like the estimate's (outside the sector they are not convex)
    weights = (premise_from_estimate(trace.z_true[:, :4])
               if scenario.observer.premise == "measured" else None)
    traj = observer.run(trace.u, trace.y, x1_initial, weights)
    return traj.x1, traj.x2, traj.y, traj.weights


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
        mu_true=sector_weights(trace.z_true[:, 1]),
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
    sector ``|thl| <= pi`` (unless the scenario waives it), in the lipschitz certificate's
    region for that method, in the mean-value certificate's region when the scenario asks
    (``bounds.require_certified_region``), and MuJoCo raised no warning."""
    thl_max = float(np.max(np.abs(record.z_true[:, 1])))
    in_sector = sector_ok(record.z_true[:, 1])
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
        failure = (f"the link angle left the sector |thl| <= pi (max {thl_max:.3f} rad): "
                   "the T-S model is not valid there")
    elif warnings:
        failure = f"the simulation is not trustworthy: MuJoCo warned {'; '.join(warnings)}"
    return Verdict(passed=bool(passed), in_sector=bool(in_sector), in_region=bool(in_region),
                   covered=covered, thl_max=thl_max, failure=failure)


def run_scenario(scenario: Scenario, *, progress: bool = False, built: Built | None = None,
                 synthesis: SynthesisResult | None = None,
                 certificate: Certificate | None = None,
                 paper_theorem: SynthesisResult | None = None) -> RunResult:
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

    Returns
    -------
    RunResult
        ``summary`` is deterministic for a given scenario and seed except the wall-clock
        fields (``timing`` and the synthesis ``*_time_s``).
    """
    wall0 = time.perf_counter()
    if built is None:
        built = build(scenario)
    aug = augmented_model(built.model)
    if synthesis is None:
        synthesis = design_observer(scenario, built.model, aug=aug, params=built.params)
    synthesis_s = time.perf_counter() - wall0
    trace = simulate(scenario, built.plant, progress=progress)
    est = estimate(scenario, built, aug, synthesis, trace)
    record = _record(scenario, aug, trace, est.x1, est.x2, est.y_hat, est.weights)
    estimators = estimators_metrics(record, scenario.bounds, est.baselines,
                                    ts_cost_per_sample_us=est.cost_per_sample_us)
    metrics = judge(estimators[scenario.bounds.judge], scenario.bounds, record.state_names)
    if certificate is None:
        certificate = certify_design(scenario, aug, synthesis)
    plant = _plant_summary(scenario, built)
    model = _model_summary(scenario, built, plant.parameters)
    cert = _certificate_summary(scenario, certificate, record,
                                plant_matches_model=plant_matches_model(plant, model))
    result = verdict(scenario, synthesis, metrics, record, trace.warnings, cert)
    sections = _Sections(plant=plant, model=model, certificate=cert, estimators={
        name: EstimatorSummary.from_dict(m, source=f"estimators.{name}")
        for name, m in estimators.items()})
    timing = Timing(wall_s=time.perf_counter() - wall0, simulate_s=trace.simulate_s,
                    synthesis_s=synthesis_s)
    summary = _summary(scenario, built, synthesis, paper_theorem, metrics, record, result,
                       trace.warnings, timing, sections)
    record.baselines = {name: (tr.z_est, tr.f_est) for name, tr in est.baselines.items()}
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


def _summary(scenario: Scenario, built: Built, synthesis: SynthesisResult,
             paper_theorem: SynthesisResult | None, metrics: dict, record: RunRecord,
             result: Verdict, warnings: list[str], timing: Timing, sections: _Sections
             ) -> RunSummary:
    """The run's :class:`~testbed.summary.RunSummary` (``summary.json``)."""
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
    """The ``[observer]`` table as run (``robust_scale`` left out when empty)."""
    d = scenario.observer.model_dump()
    d["robust_scale"] = {k: list(v) for k, v in d["robust_scale"].items()} or None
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


def _model_summary(scenario: Scenario, built: Built, plant: dict[str, float]
                   ) -> ModelSummary:
    """What the observer was designed on, and how far the plant (``plant``: its
    parameters as read back) is from it."""
    return ModelSummary(
        mjcf=_display_path(scenario.model_mjcf_path()),
        discretisation=scenario.observer.discretisation,
        parameters=built.params.to_dict(),
        mismatch=relative_mismatch(plant, built.params),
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
