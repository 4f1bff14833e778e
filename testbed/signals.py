"""Input signals and fault schedules, sampled on the observer's grid ``t_k = k T``.

Each fault is a small object that checks its own bounds (the scenario schema already did)
and produces its per-sample values; noise is drawn from the scenario's seeded generator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from testbed.record import FaultWindow
from testbed.scenario import FaultConfig, InputConfig, Scenario

__all__ = ["FaultSchedule", "InputSignal"]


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
                                       float(f.magnitude), channel=f.channel))
        return cls(actuator=fa, sensor=fs, stuck=stuck, stuck_onset=onset_idx, windows=windows)


def _profile(f: FaultConfig, t: np.ndarray) -> np.ndarray:
    if f.kind == "step":
        return np.full(t.shape, f.magnitude)
    if f.kind == "ramp":
        return f.magnitude * np.clip((t - f.start_s) / (f.end_s - f.start_s), 0.0, 1.0)
    return np.zeros(t.shape)
