"""The closed loop: MuJoCo plant, faults, sampling, the observer, and the run summary.

One sample ``k`` (time ``t_k = k T``) does, in this order:

1. read the plant's angles and velocities at ``t_k`` and draw this sample's noise;
2. compute ``u_k`` (open loop, or the PD law on the *measured* motor angle);
3. apply ``u_k + fa_k`` to the motor (``Fa = B``) and read the descriptor state ``z_k``
   (the accelerations belong to ``u_k``, as in the algebraic rows of eq. 43);
4. form ``y_k = C z_k + Fs fs_k + noise``, quantise, drop (NaN) with the scenario's
   probability, or freeze the faulty channel for a stuck sensor;
5. one observer step (17) with ``(u_k, y_k)``;
6. advance the physics by ``T / dt`` steps with the input held (zero-order hold).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from observer import FuzzyObserver, SynthesisResult, augmented_model, synthesize
from observer.model import DescriptorTSModel
from testbed.metrics import evaluate
from testbed.plant import FlexibleJointPlant
from testbed.record import RunRecord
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
from testbed.scenario import Scenario
from testbed.signals import FaultSchedule, InputSignal

__all__ = ["RunResult", "build_model", "design_observer", "run_scenario"]

FAULT_UNITS = {"fa": "V", "fs": "rad"}


@dataclass
class RunResult:
    """A finished run: the record, the summary (``summary.json``) and the synthesis."""

    record: RunRecord
    summary: dict
    synthesis: SynthesisResult


def build_model(scenario: Scenario, plant: FlexibleJointPlant | None = None
                ) -> tuple[FlexibleJointPlant, RobotParameters, DescriptorTSModel]:
    """The plant and the observer's T-S model, derived from the compiled MJCF."""
    if plant is None:
        try:
            plant = FlexibleJointPlant(
                scenario.mjcf_path(),
                integrator=scenario.plant.integrator,
                timestep=scenario.plant.timestep_s,
            )
        except ValueError as exc:  # MuJoCo's XML parser or a missing named element
            raise ValueError(f"{scenario.path}: plant.mjcf: {scenario.mjcf_path()}: {exc}") \
                from None
    params = RobotParameters.from_mujoco(plant.model)
    model = robot_ts_model(
        params,
        scenario.sampling.sample_time_s,
        outputs=tuple(scenario.sampling.outputs),
        sensor_fault_output=scenario.sampling.sensor_fault_output,
        actuator_fault=True,
        discretisation=scenario.observer.discretisation,
    )
    return plant, params, model


def design_observer(scenario: Scenario, model: DescriptorTSModel, *, method: str | None = None,
                    beta: float | None = None, aug=None) -> SynthesisResult:
    """Synthesise the gains for the scenario's observer settings (or overrides)."""
    obs = scenario.observer
    aug = augmented_model(model) if aug is None else aug
    method = method or obs.method
    ell = None
    if method == "lipschitz":
        ell = premise_mismatch_lipschitz(aug, obs.link_angle_bound_rad)
    return synthesize(
        aug,
        method=method,
        beta=obs.beta if beta is None else beta,
        margin=obs.margin,
        relaxation=obs.relaxation,
        lipschitz_constant=ell,
    )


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


def run_scenario(scenario: Scenario, *, progress: bool = False, built=None) -> RunResult:
    """Run a scenario end to end and evaluate it against its bounds.

    Parameters
    ----------
    scenario : Scenario
    progress : bool
        Print a progress line on stderr.
    built : tuple, optional
        ``build_model(scenario)`` already done by the caller (the CLI validates first).

    Returns
    -------
    RunResult
        ``summary`` is deterministic for a given scenario and seed except the wall-clock
        fields (``timing`` and the synthesis ``*_time_s``).
    """
    wall0 = time.perf_counter()
    plant, params, model = build_model(scenario) if built is None else built
    aug = augmented_model(model)
    synth_result = design_observer(scenario, model, aug=aug)
    paper_check = synthesize(aug, method="paper", beta=0.5, margin=scenario.observer.margin)
    synthesis_s = time.perf_counter() - wall0

    T = scenario.sampling.sample_time_s
    N = scenario.n_samples
    t = np.arange(N) * T
    steps = scenario.steps_per_sample
    rng = np.random.default_rng(scenario.seed)
    outputs = list(scenario.sampling.outputs)
    out_idx = np.array([STATE_NAMES.index(o) for o in outputs])
    p = len(outputs)
    fault_names = scenario.fault_names
    nf = len(fault_names)
    fs_col = (outputs.index(scenario.sampling.sensor_fault_output)
              if scenario.sampling.sensor_fault_output is not None else None)
    noise_std = np.array([scenario.sampling.sensors.get(o).noise_std
                          if o in scenario.sampling.sensors else 0.0 for o in outputs])
    quant = np.array([scenario.sampling.sensors.get(o).quantisation
                      if o in scenario.sampling.sensors else 0.0 for o in outputs])
    faults = FaultSchedule.from_scenario(scenario, t)
    u_sig = InputSignal(scenario.input, t, scenario.horizon_s)

    ic = scenario.plant.initial
    plant.reset(ic.motor_angle, ic.link_angle, ic.motor_velocity, ic.link_velocity)

    z_true = np.empty((N, 6))
    y = np.empty((N, p))
    u = np.empty((N, 1))
    f_true = np.zeros((N, nf))
    qpos = np.empty((N, plant.model.nq))
    x1h = np.zeros(aug.n1)
    if scenario.observer.initial_estimate is not None:
        x1h = np.asarray(scenario.observer.initial_estimate, dtype=float)
    x1_est = np.empty((N, aug.n1))
    x2_est = np.empty((N, aug.Mt.shape[1]))
    y_est = np.empty((N, p))
    mu_est = np.empty((N, aug.q))
    stuck_value = np.nan
    observer = None
    if synth_result.feasible:
        observer = FuzzyObserver(aug, synth_result.gains, premise_from_estimate)
    show = _progress_printer(sys.stderr) if progress else None
    measured_premise = scenario.observer.premise == "measured"
    noise = rng.standard_normal((N, p)) * noise_std
    drops = rng.random(N) < scenario.sampling.drop_probability
    m_idx = outputs.index("motor_angle") if "motor_angle" in outputs else None
    w_idx = outputs.index("motor_velocity") if "motor_velocity" in outputs else None

    nz = quant > 0
    quantised = bool(nz.any())
    sim0 = time.perf_counter()
    for k in range(N):
        # 1-2: the input from this sample's measurement (positions and velocities only).
        if u_sig.closed_loop:
            pre = np.array([plant.motor_angle(), plant.motor_velocity()])
            ma = pre[0] + noise[k, m_idx]
            mv = pre[1] + noise[k, w_idx] if w_idx is not None else pre[1]
            if drops[k]:
                ma = mv = np.nan
            u[k, 0] = u_sig.value(k, ma, mv)
        else:
            u[k, 0] = u_sig.value(k, 0.0, 0.0)
        # 3: apply the input plus the actuator fault, read z_k.
        plant.set_input(u[k, 0], faults.actuator[k])
        z = plant.descriptor_state()
        z_true[k] = z
        qpos[k] = plant.qpos()
        # 4: sample the outputs.
        yk = z[out_idx] + noise[k]
        f_true[k, 0] = faults.actuator[k]
        if fs_col is not None:
            yk[fs_col] += faults.sensor[k]
            f_true[k, 1] = faults.sensor[k]
            if faults.stuck[k]:
                # The reading freezes at its value at the onset (taken before any drop of
                # that sample); the sensor fault the observer should estimate is then the
                # whole deviation y - C z.
                if faults.stuck_onset[k] == k:
                    stuck_value = yk[fs_col]
                yk[fs_col] = stuck_value
                f_true[k, 1] = yk[fs_col] - z[out_idx[fs_col]]
        if quantised:
            yk[nz] = np.round(yk[nz] / quant[nz]) * quant[nz]
        if drops[k]:
            yk[:] = np.nan
        y[k] = yk
        # 5: the observer.
        if observer is not None:
            # measured premise: weights from the true link angle, projected onto the
            # convex set like the estimate's (outside the sector they are not convex)
            w = premise_from_estimate(z[:4]) if measured_premise else None
            x1_est[k] = x1h
            x1h, x2_est[k], y_est[k], mu_est[k] = observer.step(x1h, u[k], yk, w)
        # 6: physics with the input held.
        plant.advance(steps)
        if show is not None and (k % 200 == 0 or k == N - 1):
            show((k + 1) / N)
    simulate_s = time.perf_counter() - sim0
    if observer is None:
        x1_est[:] = np.nan
        x2_est[:] = np.nan
        y_est[:] = np.nan
        mu_est[:] = np.nan

    z_est = np.concatenate([x1_est[:, : aug.r], x2_est], axis=1)
    record = RunRecord(
        t=t,
        u=u,
        z_true=z_true,
        z_est=z_est,
        f_true=f_true,
        f_est=x1_est[:, aug.r :],
        y=y,
        y_est=y_est,
        mu_true=sector_weights(z_true[:, 1]),
        mu_est=mu_est,
        qpos=qpos,
        state_names=STATE_NAMES,
        state_units=STATE_UNITS,
        fault_names=fault_names,
        fault_units=tuple(FAULT_UNITS[f] for f in fault_names),
        output_names=tuple(outputs),
        input_names=("u",),
        windows=faults.windows,
    )
    metrics = evaluate(record, scenario.bounds)
    in_sector = sector_ok(z_true[:, 1])
    warnings = plant.check_warnings()
    in_region = (synth_result.method != "lipschitz"
                 or float(np.max(np.abs(z_true[:, 1]))) <= scenario.observer.link_angle_bound_rad)
    passed = (
        synth_result.feasible
        and metrics["pass"]
        and (in_sector or not scenario.bounds.require_sector)
        and in_region
        and not warnings
    )
    summary = {
        "scenario": scenario.name,
        "scenario_file": _display_path(scenario.path),
        "description": scenario.description,
        "expect": scenario.expect,
        "pass": bool(passed),
        "seed": scenario.seed,
        "synthesis": _synthesis_summary(synth_result, x1_names(model), outputs),
        "paper_theorem": _synthesis_summary(paper_check, x1_names(model), outputs),
        "faults": metrics["faults"],
        "signals": metrics["signals"],
        "sector_ok": bool(in_sector),
        "max_abs_link_angle": float(np.max(np.abs(z_true[:, 1]))),
        # For method 'lipschitz': did the plant stay in the certificate's region?
        "certified_region_ok": bool(in_region) if synth_result.method == "lipschitz" else None,
        "max_premise_mismatch": float(np.nanmax(np.abs(record.mu_true - mu_est)))
        if observer is not None else None,
        "mujoco_warnings": warnings,
        "plant": {
            "mjcf": _display_path(scenario.mjcf_path()),
            "integrator": scenario.plant.integrator,
            "timestep_s": scenario.plant.timestep_s,
            "parameters": params.to_dict(),
        },
        "observer": scenario.observer.model_dump(),
        "samples": N,
        "sample_time_s": T,
        "timing": {
            "wall_s": time.perf_counter() - wall0,
            "simulate_s": simulate_s,
            "synthesis_s": synthesis_s,
        },
    }
    if not synth_result.feasible:
        summary["failure"] = f"no observer: synthesis infeasible: {synth_result.reason}"
    elif not in_region:
        summary["failure"] = (
            f"the link angle left the lipschitz certificate's region |thl| <= "
            f"{scenario.observer.link_angle_bound_rad} rad (max "
            f"{summary['max_abs_link_angle']:.3f} rad)"
        )
    elif not in_sector:
        summary["failure"] = (
            f"the link angle left the sector |thl| <= pi (max "
            f"{summary['max_abs_link_angle']:.3f} rad): the T-S model is not valid there"
        )
    record.meta = {
        "scenario": scenario.name,
        "scenario_file": _display_path(scenario.path),
        "mjcf": _display_path(scenario.mjcf_path()),
        "method": synth_result.method,
        "beta": synth_result.beta,
        "gains": None if synth_result.gains is None else synth_result.gains.tolist(),
        "pass": bool(passed),
        "seed": scenario.seed,
    }
    return RunResult(record=record, summary=summary, synthesis=synth_result)


def _display_path(path) -> str:
    """A path relative to the repository when inside it (portable summaries)."""
    from pathlib import Path

    from testbed.scenario import REPO_ROOT

    p = Path(path).resolve()
    try:
        return str(p.relative_to(REPO_ROOT))
    except ValueError:
        return str(p)


def x1_names(model: DescriptorTSModel) -> list[str]:
    """Names of the augmented state ``X1 = [z1..z_r, faults]`` (the gains' row order)."""
    return [*model.state_names[: model.r], *model.fault_names]


def _synthesis_summary(res: SynthesisResult, rows: list[str], outputs: list[str]) -> dict:
    d = res.to_dict()
    d["gain_rows"] = rows
    d["gain_columns"] = list(outputs)
    d.pop("lyapunov", None)
    return d
