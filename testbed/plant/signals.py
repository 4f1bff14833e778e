"""Input signals and fault schedules, sampled on the observer's grid ``t_k = k T``.

Each fault is a small object that checks its own bounds (the scenario schema already did)
and produces its per-sample values; noise is drawn from the scenario's seeded generator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from testbed.scenario import FaultConfig, InputConfig, Scenario
from testbed.scenario.faults import episodes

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
        ``"step"``, ``"ramp"``, ``"stuck"``, ``"gain"``, ``"noise"`` or ``"intermittent"``
        (one window per on-pulse); see :mod:`testbed.scenario.faults`.
    onset_s, end_s : float
        Start and end of the episode, seconds of simulation time.
    magnitude : float
        Step height (step, intermittent), final value (ramp), lost fraction or gain error
        (gain), noise std (noise) or 0 (stuck: value frozen at onset).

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

    def open_loop_values(self) -> np.ndarray:
        """``u_k`` of every sample at once, for an open-loop input: :meth:`value` of each.

        Raises
        ------
        ValueError
            The input is a feedback law (``kind = "pd"``): it needs the measurements.
        """
        if self.closed_loop:
            raise ValueError("input.kind: a feedback law has no open-loop values")
        u = np.asarray(self.open_loop, dtype=float)
        if self.cfg.limit_v is not None:
            u = np.clip(u, -self.cfg.limit_v, self.cfg.limit_v)
        return u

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
        One per episode; an intermittent fault gives one window per on-pulse.
    actuator_gain : (N,) lost fraction ``a`` of the input (kind ``"gain"``), 0 elsewhere:
        the motor receives ``(1 - a) u``, i.e. the additive fault ``-a u``
        (:meth:`actuator_fault`).
    sensor_gain : (N,) gain error ``e`` of the faulty output (kind ``"gain"``), 0 elsewhere:
        the reading is ``(1 + e) y``.
    sensor_noise_std : (N,) std of a noise burst on the faulty output (kind ``"noise"``).
    """

    actuator: np.ndarray
    sensor: np.ndarray
    stuck: np.ndarray
    stuck_onset: np.ndarray
    windows: list[FaultWindow]
    actuator_gain: np.ndarray | None = None
    sensor_gain: np.ndarray | None = None
    sensor_noise_std: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = self.actuator.shape
        for name in ("actuator_gain", "sensor_gain", "sensor_noise_std"):
            if getattr(self, name) is None:
                setattr(self, name, np.zeros(n))

    @property
    def has_actuator_gain(self) -> bool:
        """Some sample has a loss of actuator effectiveness."""
        return bool(np.any(self.actuator_gain))

    def actuator_fault(self, k: int, applied: float) -> float:
        """The additive actuator fault of sample ``k`` given the input the motor is sent:
        ``fa_k - a_k u`` (loss of effectiveness ``a_k``: the motor receives ``(1 - a_k) u``)."""
        if self.actuator_gain[k]:
            return float(self.actuator[k] - self.actuator_gain[k] * applied)
        return float(self.actuator[k])

    def actuator_faults(self, applied: np.ndarray) -> np.ndarray:
        """:meth:`actuator_fault` of every sample at once (``applied``: (N,) the inputs the
        motor is sent), the same operations element by element."""
        applied = np.asarray(applied, dtype=float)
        return np.where(self.actuator_gain != 0,
                        self.actuator - self.actuator_gain * applied, self.actuator)

    @classmethod
    def from_scenario(cls, scenario: Scenario, t: np.ndarray) -> FaultSchedule:
        """Build the schedule of ``scenario.faults`` on the sample times ``t``."""
        n = t.size
        arrays = {name: np.zeros(n) for name in ("actuator", "sensor", "actuator_gain",
                                                  "sensor_gain", "sensor_noise_std")}
        stuck = np.zeros(n, dtype=bool)
        onset_idx = np.full(n, -1)
        windows = []
        for f in scenario.faults:
            name = "fa" if f.channel == "actuator" else "fs"
            for onset, end in episodes(f):
                mask = (t >= onset - 1e-12) & (t < end - 1e-12)
                if f.kind == "stuck":
                    stuck |= mask
                    first = np.flatnonzero(mask)
                    if first.size:
                        onset_idx[mask] = first[0]
                else:
                    target = _TARGET[f.kind].get(f.channel, f.channel)
                    arrays[target][mask] = _profile(f, t)[mask]
                windows.append(FaultWindow(name, f.kind, float(onset), float(end),
                                           float(f.magnitude)))
        return cls(stuck=stuck, stuck_onset=onset_idx, windows=windows, **arrays)


#: Which array of :class:`FaultSchedule` a kind writes, per channel (default: the
#: channel's additive array).
_TARGET: dict[str, dict[str, str]] = {
    "step": {}, "ramp": {}, "intermittent": {},
    "gain": {"actuator": "actuator_gain", "sensor": "sensor_gain"},
    "noise": {"sensor": "sensor_noise_std"},
}


def _profile(f: FaultConfig, t: np.ndarray) -> np.ndarray:
    """The value of ``f`` on its own array at the times ``t`` (used on its window only)."""
    if f.kind == "ramp":
        return f.magnitude * np.clip((t - f.start_s) / (f.end_s - f.start_s), 0.0, 1.0)
    if f.kind == "stuck":
        return np.zeros(t.shape)
    return np.full(t.shape, f.magnitude)


class SensorSampler:
    """What the sensors deliver at each sample: ``y_k = C z_k + Fs fs_k + noise``, shaped.

    Sensor effects in the order they act: the sensor fault (additive, a gain error
    ``e y`` or a noise burst), noise, a stuck reading (frozen at its value at the onset,
    before any drop of that sample), quantisation, and a dropped sample (NaN in every
    channel). The noise and the drops are drawn once, up front, from the scenario's seeded
    generator: ``standard_normal((N, p))`` then ``random(N)``, in that order, then (only
    when the scenario has a noise burst) ``standard_normal(N)`` for the burst.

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
        # Drawn after the others, so that a scenario without a burst draws what it always did.
        self.burst = (rng.standard_normal(n) * faults.sensor_noise_std
                      if np.any(faults.sensor_noise_std) else None)
        self._gain_or_burst = self.burst is not None or bool(np.any(faults.sensor_gain))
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

    def sample_all(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(y, f)`` of every sample, (N, p) and (N, nf): :meth:`sample` of each row of ``z``.

        The same operations on whole columns; a stuck sensor (whose frozen value is
        per-sample state) is sampled row by row with :meth:`sample`.
        """
        f = self.faults
        col = self.fault_column
        if col is not None and f.stuck.any():
            rows = [self.sample(k, z[k]) for k in range(len(z))]
            return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])
        y = z[:, self.output_index] + self.noise
        fk = np.zeros((len(z), 1 if col is None else 2))
        fk[:, 0] = f.actuator
        if col is not None:
            fs = f.sensor
            if self._gain_or_burst:  # as sample(): (fs + e z) + burst, element by element
                fs = (fs + f.sensor_gain * z[:, self.output_index[col]]
                      + (self.burst if self.burst is not None else 0.0))
            y[:, col] += fs
            fk[:, 1] = fs
        if self._quant.size:
            y[:, self._quant_mask] = (np.round(y[:, self._quant_mask] / self._quant)
                                      * self._quant)
        y[self.dropped] = np.nan
        return y, fk

    def sample(self, k: int, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(y_k, f_k)``: the reading of sample ``k`` and the faults it should reveal.

        ``f_k = [fa_k, fs_k]``; for a stuck sensor ``fs_k`` is the whole deviation
        ``y - C z`` of the frozen channel, for a gain error ``e_k (C z)``, for a noise burst
        the burst's sample (``fa_k`` is the additive actuator fault; a loss of
        effectiveness is the caller's, :meth:`FaultSchedule.actuator_fault`).
        """
        f = self.faults
        y = z[self.output_index] + self.noise[k]
        col = self.fault_column
        fk = np.zeros(1 if col is None else 2)
        fk[0] = f.actuator[k]
        if col is not None:
            fs_k = f.sensor[k]
            if self._gain_or_burst:
                fs_k = (fs_k + f.sensor_gain[k] * z[self.output_index[col]]
                        + (self.burst[k] if self.burst is not None else 0.0))
            y[col] += fs_k
            fk[1] = fs_k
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
