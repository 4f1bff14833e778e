"""Input signals and fault schedules, sampled on the observer's grid ``t_k = k T``.

Each fault is a small object that checks its own bounds (the scenario schema already did)
and produces its per-sample values; noise is drawn from the scenario's seeded generator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from testbed.scenario import FaultConfig, InputConfig, Scenario

__all__ = ["FaultChannel", "FaultSchedule", "FaultWindow", "InputSignal", "SensorSampler"]

FaultChannel = Literal["actuator", "sensor"]


@dataclass(frozen=True)
class FaultWindow:
    """One injected fault episode.

    Attributes
    ----------
    name : str
        Name of the estimated fault it shows in, e.g. ``"fa"`` or ``"fs"``.
    kind : str
        ``"step"``, ``"ramp"`` or ``"stuck"``.
    onset_s, end_s : float
        Start and end of the episode, seconds of simulation time.
    magnitude : float
        Step height (step), final value (ramp) or 0 (stuck: value frozen at onset).

    Where the fault enters the plant is its column's channel
    (:attr:`testbed.run.record.RunRecord.fault_channels`), stored there once.
    """

    name: str
    kind: str
    onset_s: float
    end_s: float
    magnitude: float


class InputSignal:
    """The input u of a scenario (volts), open loop or a PD loop on measured motor angle."""

    def __init__(self, cfg: InputConfig, t: np.ndarray, horizon_s: float):
        self.cfg = cfg
        self.closed_loop = cfg.kind == "pd"
        amps = np.asarray(cfg.amplitudes, dtype=float)
        freqs = np.asarray(cfg.frequencies_rad_s, dtype=float)
        phases = np.zeros_like(amps) if cfg.phases is None else np.asarray(cfg.phases, float)
        sines = cfg.offset + (amps * np.sin(np.outer(t, freqs) + phases)).sum(axis=1)
        if cfg.kind in ("sines", "pd"):
            self.open_loop = sines  # the PD reference r(t) for "pd"
        elif cfg.kind == "steps":
            idx = np.searchsorted(np.asarray(cfg.times_s), t, side="right") - 1
            vals = np.concatenate([[0.0], np.asarray(cfg.values, float)])
            self.open_loop = cfg.offset + vals[idx + 1]
        elif cfg.kind == "chirp":
            phase = 2 * np.pi * (cfg.f0_hz * t + (cfg.f1_hz - cfg.f0_hz) * t**2 / (2 * horizon_s))
            self.open_loop = cfg.offset + cfg.amplitude * np.sin(phase)
        else:  # pragma: no cover - the schema forbids other kinds
            raise ValueError(f"input.kind: unknown kind {cfg.kind!r}")

    def value(self, k: int, motor_angle_measured: float, motor_velocity_measured: float) -> float:
        """``u_k``; the PD law uses the measured (noisy, possibly faulty) signals."""
        if not self.closed_loop:
            u = self.open_loop[k]
        else:
            if not np.isfinite(motor_angle_measured):  # dropped sample: hold the reference
                motor_angle_measured = self.open_loop[k]
            if not np.isfinite(motor_velocity_measured):
                motor_velocity_measured = 0.0
            u = (self.cfg.kp * (self.open_loop[k] - motor_angle_measured)
                 - self.cfg.kd * motor_velocity_measured)
        if self.cfg.limit_v is not None:
            u = min(max(u, -self.cfg.limit_v), self.cfg.limit_v)
        return float(u)


@dataclass
class FaultSchedule:
    """Per-sample fault values on the grid ``t``.

    Attributes
    ----------
    actuator : (N,) additive actuator fault (volts, added to u before the gear).
    sensor : (N,) additive sensor fault on the faulty output (zero where stuck).
    stuck : (N,) bool, the faulty output is frozen at ``stuck_value``.
    stuck_onset : (N,) int, the sample whose reading is frozen (-1 where not stuck).
    windows : list of FaultWindow
    """

    actuator: np.ndarray
    sensor: np.ndarray
    stuck: np.ndarray
    stuck_onset: np.ndarray
    windows: list[FaultWindow]

    @classmethod
    def from_scenario(cls, scenario: Scenario, t: np.ndarray) -> FaultSchedule:
        """Build the schedule of ``scenario.faults`` on the sample times ``t``."""
        n = t.size
        fa = np.zeros(n)
        fs = np.zeros(n)
        stuck = np.zeros(n, dtype=bool)
        onset_idx = np.full(n, -1)
        windows = []
        for f in scenario.faults:
            mask = (t >= f.start_s - 1e-12) & (t < f.end_s - 1e-12)
            values = _profile(f, t)
            name = "fa" if f.channel == "actuator" else "fs"
            if f.kind == "stuck":
                stuck |= mask
                first = np.flatnonzero(mask)
                if first.size:
                    onset_idx[mask] = first[0]
            elif f.channel == "actuator":
                fa[mask] = values[mask]
            else:
                fs[mask] = values[mask]
            windows.append(FaultWindow(name, f.kind, float(f.start_s), float(f.end_s),
                                       float(f.magnitude)))
        return cls(actuator=fa, sensor=fs, stuck=stuck, stuck_onset=onset_idx, windows=windows)


def _profile(f: FaultConfig, t: np.ndarray) -> np.ndarray:
    if f.kind == "step":
        return np.full(t.shape, f.magnitude)
    if f.kind == "ramp":
        return f.magnitude * np.clip((t - f.start_s) / (f.end_s - f.start_s), 0.0, 1.0)
    return np.zeros(t.shape)


class SensorSampler:
    """What the sensors deliver at each sample: ``y_k = C z_k + Fs fs_k + noise``, shaped.

    Sensor effects in the order they act: the additive sensor fault, noise, a stuck reading
    (frozen at its value at the onset, before any drop of that sample), quantisation, and a
    dropped sample (NaN in every channel). The noise and the drops are drawn once, up
    front, from the scenario's seeded generator: ``standard_normal((N, p))`` then
    ``random(N)``, in that order.

    Parameters
    ----------
    scenario : Scenario
    faults : FaultSchedule
    rng : numpy.random.Generator
    state_names : sequence of str
        Names of the descriptor state's entries (the columns of ``z``).

    Attributes
    ----------
    noise_std, quantisation : (p,) per output channel (0 where not set).
    """

    def __init__(self, scenario: Scenario, faults: FaultSchedule, rng: np.random.Generator,
                 state_names) -> None:
        sampling = scenario.sampling
        outputs = list(sampling.outputs)
        n = scenario.n_samples
        self.outputs = outputs
        self.faults = faults
        self.output_index = np.array([list(state_names).index(o) for o in outputs])
        self.fault_column = (outputs.index(sampling.sensor_fault_output)
                             if sampling.sensor_fault_output is not None else None)
        noise_std = np.array([sampling.sensors[o].noise_std if o in sampling.sensors else 0.0
                              for o in outputs])
        quant = np.array([sampling.sensors[o].quantisation if o in sampling.sensors else 0.0
                          for o in outputs])
        self.noise_std, self.quantisation = noise_std, quant
        self.noise = rng.standard_normal((n, len(outputs))) * noise_std
        self.dropped = rng.random(n) < sampling.drop_probability
        self._quant_mask = quant > 0
        self._quant = quant[self._quant_mask]
        self._stuck_value = np.nan
        self._motor_angle = outputs.index("motor_angle") if "motor_angle" in outputs else None
        self._motor_velocity = (outputs.index("motor_velocity")
                                if "motor_velocity" in outputs else None)

    def control_measurement(self, k: int, motor_angle: float, motor_velocity: float
                            ) -> tuple[float, float]:
        """The motor angle and velocity a feedback law sees at sample ``k`` (NaN if dropped).

        The same noise as in ``y_k``; the velocity is exact where it is not an output.
        """
        ma = motor_angle + self.noise[k, self._motor_angle]
        mv = (motor_velocity + self.noise[k, self._motor_velocity]
              if self._motor_velocity is not None else motor_velocity)
        if self.dropped[k]:
            return np.nan, np.nan
        return ma, mv

    def sample(self, k: int, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(y_k, f_k)``: the reading of sample ``k`` and the faults it should reveal.

        ``f_k = [fa_k, fs_k]``; for a stuck sensor ``fs_k`` is the whole deviation
        ``y - C z`` of the frozen channel.
        """
        f = self.faults
        y = z[self.output_index] + self.noise[k]
        col = self.fault_column
        fk = np.zeros(1 if col is None else 2)
        fk[0] = f.actuator[k]
        if col is not None:
            y[col] += f.sensor[k]
            fk[1] = f.sensor[k]
            if f.stuck[k]:
                if f.stuck_onset[k] == k:
                    self._stuck_value = y[col]
                y[col] = self._stuck_value
                fk[1] = y[col] - z[self.output_index[col]]
        if self._quant.size:
            y[self._quant_mask] = np.round(y[self._quant_mask] / self._quant) * self._quant
        if self.dropped[k]:
            y[:] = np.nan
        return y, fk
