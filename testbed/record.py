"""The arrays of one closed-loop run: what the metrics, the Rerun log and the report read.

One :class:`RunRecord` is produced by :func:`testbed.runner.run_scenario`; every consumer
(metrics, ``testbed.recording`` for Rerun, ``testbed.report``) reads it and nothing else,
so the numbers in ``summary.json``, the ``.rrd`` and the figures are the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["FaultWindow", "RunRecord"]


@dataclass(frozen=True)
class FaultWindow:
    """One injected fault episode.

    Attributes
    ----------
    name : str
        Fault channel name, e.g. ``"fa"`` (actuator) or ``"fs"`` (sensor).
    kind : str
        ``"step"``, ``"ramp"`` or ``"stuck"``.
    onset_s, end_s : float
        Start and end of the episode, seconds of simulation time.
    magnitude : float
        Step height (step), final value (ramp) or 0 (stuck: value frozen at onset).
    """

    name: str
    kind: str
    onset_s: float
    end_s: float
    magnitude: float


@dataclass
class RunRecord:
    """Sampled signals of a run, one row per observer sample ``k`` (time ``t[k] = k T``).

    Shapes: ``N`` samples, ``n`` descriptor states, ``nf`` faults, ``p`` outputs,
    ``m`` inputs, ``q`` rules.

    Attributes
    ----------
    t : (N,) simulation time in seconds.
    u : (N, m) input applied (volts) over ``[t_k, t_k + T)``, before the actuator fault.
    z_true : (N, n) descriptor state of the MuJoCo plant at ``t_k``: angles, velocities,
        accelerations.
    z_est : (N, n) observer estimate ``[X1h_k (differential part); X2h_k]``.
    f_true : (N, nf) injected fault values (actuator then sensor), as the observer
        should see them (e.g. a stuck sensor's effective additive offset).
    f_est : (N, nf) observer fault estimates.
    y : (N, p) measured outputs handed to the observer (faults, noise, NaN for drops).
    y_est : (N, p) output estimate ``yh_k``.
    mu_true : (N, q) rule weights from the true state.
    mu_est : (N, q) rule weights from the estimate (what the observer uses).
    qpos : (N, nq) MuJoCo ``qpos`` at each sample, for the 3D view.
    state_names, state_units, fault_names, fault_units, output_names, input_names :
        labels, aligned with the columns above.
    windows : list of FaultWindow
    meta : dict
        JSON-serialisable: scenario name and path, mjcf path, synthesis method, beta,
        gains, pass/fail, seed.
    """

    t: np.ndarray
    u: np.ndarray
    z_true: np.ndarray
    z_est: np.ndarray
    f_true: np.ndarray
    f_est: np.ndarray
    y: np.ndarray
    y_est: np.ndarray
    mu_true: np.ndarray
    mu_est: np.ndarray
    qpos: np.ndarray
    state_names: tuple[str, ...]
    state_units: tuple[str, ...]
    fault_names: tuple[str, ...]
    fault_units: tuple[str, ...]
    output_names: tuple[str, ...]
    input_names: tuple[str, ...]
    windows: list[FaultWindow] = field(default_factory=list)
    meta: dict = field(default_factory=dict)

    @property
    def n_samples(self) -> int:
        """Number of samples ``N``."""
        return int(self.t.shape[0])

    def save_npz(self, path) -> None:
        """Write the arrays and labels to ``path`` (``.npz``), for the report and tests."""
        import json

        np.savez_compressed(
            path,
            t=self.t,
            u=self.u,
            z_true=self.z_true,
            z_est=self.z_est,
            f_true=self.f_true,
            f_est=self.f_est,
            y=self.y,
            y_est=self.y_est,
            mu_true=self.mu_true,
            mu_est=self.mu_est,
            qpos=self.qpos,
            labels=json.dumps(
                {
                    "state_names": self.state_names,
                    "state_units": self.state_units,
                    "fault_names": self.fault_names,
                    "fault_units": self.fault_units,
                    "output_names": self.output_names,
                    "input_names": self.input_names,
                    "windows": [w.__dict__ for w in self.windows],
                    "meta": self.meta,
                }
            ),
        )

    @classmethod
    def load_npz(cls, path) -> RunRecord:
        """Read a record written by :meth:`save_npz`."""
        import json

        with np.load(path, allow_pickle=False) as data:
            labels = json.loads(str(data["labels"]))
            arrays = {k: data[k] for k in data.files if k != "labels"}
        return cls(
            **arrays,
            state_names=tuple(labels["state_names"]),
            state_units=tuple(labels["state_units"]),
            fault_names=tuple(labels["fault_names"]),
            fault_units=tuple(labels["fault_units"]),
            output_names=tuple(labels["output_names"]),
            input_names=tuple(labels["input_names"]),
            windows=[FaultWindow(**w) for w in labels["windows"]],
            meta=labels["meta"],
        )
