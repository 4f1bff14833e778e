"""Synthetic runs for the recording and report tests (no MuJoCo simulation, no solver).

:func:`make_record` builds a :class:`~testbed.run.record.RunRecord` shaped like the robot's
(6 descriptor states, actuator and sensor faults, 3 outputs with dropped samples, 2
rules) (its summary: tests/summary_factory.py); :data:`TWO_HINGE_MJCF` a tiny model
whose ``nq`` matches the record's ``qpos``; :data:`OWN_MODEL` a model file;
:data:`REFERENCE` the robot's parameters of docs/method.md section 8; :data:`REPO`.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np

from testbed.plant.signals import FaultWindow
from testbed.robot.parameters import STATE_NAMES, STATE_UNITS
from testbed.run.record import RunRecord

__all__ = [
    "OWN_MODEL",
    "REFERENCE",
    "REPO",
    "ROUNDING_RTOL",
    "TWO_HINGE_MJCF",
    "assert_rounding_close",
    "ekf_rounding_rtol",
    "make_record",
    "slim",
    "write_mjcf",
]

#: How far a compiled record loop may be from the numpy loop, norm-wise relative: both
#: round every operation (~1e-16) and the recursions carry that over a record.  On the 30
#: shipped scenarios the largest differences are 2.2e-14 (T-S observer) and 2.6e-12 (the
#: Kalman predictor, 2-norm ~24); a wrong term or index differs by 1e-4 or more.  The EKF,
#: which starts at P0 / R ~ 1e6-1e8, rounds more (1.7e-10 on worn_robot): its tests bound it
#: by the spread between numpy's own two forms of the filter instead.
ROUNDING_RTOL = 1e-10


def assert_rounding_close(actual, desired, rtol: float = ROUNDING_RTOL) -> None:
    """``actual`` equals ``desired`` up to rounding, norm-wise: every entry within ``rtol``
    times the largest magnitude of ``desired`` (and NaN where ``desired`` is NaN).

    Norm-wise, not entry by entry: the recursions' matrices mix the rounding of every
    state into every other, so a small entry (a fault of 0.03 next to angles of 1.5)
    carries the rounding of the large ones (Higham, *Accuracy and Stability of Numerical
    Algorithms*, 2nd ed., section 3.5)."""
    actual, desired = np.asarray(actual, float), np.asarray(desired, float)
    assert actual.shape == desired.shape
    np.testing.assert_array_equal(np.isnan(actual), np.isnan(desired))
    bound = np.broadcast_to(rtol * np.nanmax(np.abs(desired)) + 1e-300, desired.shape)
    np.testing.assert_array_less(np.nan_to_num(np.abs(actual - desired)), bound)


def ekf_rounding_rtol(ekf, u, y) -> float:
    """The rounding a compiled loop of the estimator ``ekf`` (the EKF with a linear output)
    is allowed on ``(u, y)``: twice the norm-wise spread between numpy's own two forms of
    the filter, its fused loop and its separate update + predict, never below
    :data:`ROUNDING_RTOL` (an EKF that starts at ``P0 / R ~ 1e6-1e8`` rounds more)."""
    f, x, P = ekf.filter, ekf.x_initial.copy(), ekf.P_initial.copy()
    fused = f._fused.run(np.asarray(u, float), np.asarray(y, float), x.copy(), P.copy())[0]
    other = np.empty_like(fused)
    for k in range(y.shape[0]):
        other[k] = x
        x_post, P_post, _ = f._update(x, P, u[k], y[k])
        x, P = f._predict(x_post, P_post, u[k])
    spread = np.abs(other - fused).max() / np.abs(fused).max()
    assert spread > 0.0  # the two numpy forms do round differently
    return max(2.0 * spread, ROUNDING_RTOL)


#: The repository (tests/ is one level down).
REPO = Path(__file__).resolve().parents[1]

TWO_HINGE_MJCF = """
<mujoco model="two_hinge">
  <worldbody>
    <body name="motor" pos="0 0 0.1">
      <joint name="motor_hinge" type="hinge" axis="0 0 1"/>
      <geom name="rotor" type="cylinder" size="0.03 0.02" rgba="0.2 0.4 0.8 1" mass="0.3"/>
      <body name="link" pos="0 0 0.05">
        <joint name="link_hinge" type="hinge" axis="0 0 1"/>
        <geom name="arm" type="capsule" fromto="0 0 0 0.155 0 0" size="0.01"
              rgba="0.8 0.3 0.2 1" mass="0.21"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

T = 0.012


def write_mjcf(directory: Path) -> Path:
    """Write :data:`TWO_HINGE_MJCF` to ``directory/two_hinge.xml`` and return the path."""
    path = Path(directory) / "two_hinge.xml"
    path.write_text(TWO_HINGE_MJCF)
    return path


def _step_faults(t: np.ndarray, rng: np.random.Generator
                 ) -> tuple[list[FaultWindow], np.ndarray, np.ndarray]:
    """An actuator and a sensor step over parts of ``t``, and estimates that catch up."""
    n_samples, horizon = t.size, t[-1]
    windows = [
        FaultWindow("fa", "step", 0.25 * horizon, 0.6 * horizon, 0.3),
        FaultWindow("fs", "step", 0.45 * horizon, 0.8 * horizon, 0.1),
    ]
    f_true = np.zeros((n_samples, 2))
    f_est = np.zeros((n_samples, 2))
    for j, w in enumerate(windows):
        active = (t >= w.onset_s) & (t < w.end_s)
        f_true[active, j] = w.magnitude
        # First-order catch-up of the estimate after each edge (time constant 0.07 s).
        est = np.zeros(n_samples)
        for k in range(1, n_samples):
            est[k] = est[k - 1] + (T / 0.07) * (f_true[k, j] - est[k - 1])
        f_est[:, j] = est + 2e-3 * rng.standard_normal(n_samples)
    return windows, f_true, f_est


def _weights(theta: np.ndarray) -> np.ndarray:
    """The robot's rule weights of a link angle: ``mu_2 = sin(x)/x``, ``mu_1 = 1 - mu_2``."""
    mu2 = np.sinc(theta / np.pi)  # sin(x)/x, 1 at x = 0
    return np.column_stack([1.0 - mu2, mu2])


def make_record(n_samples: int = 400, *, seed: int = 0, method: str = "decay") -> RunRecord:
    """A plausible synthetic run: smooth states, step faults, estimates that converge.

    Parameters
    ----------
    n_samples : int
        Number of samples (``T = 0.012`` s apart).
    seed : int
        Seed of the measurement noise and of the dropped-sample positions.
    method : str
        Written into ``meta["method"]``.
    """
    rng = np.random.default_rng(seed)
    t = np.arange(n_samples) * T
    u = (0.5 * np.sin(5.0 * t) + 0.2 * np.sin(13.0 * t))[:, None]
    thm = 0.3 * np.sin(2.0 * t)
    thl = 0.25 * np.sin(2.0 * t - 0.3)
    z_true = np.column_stack(
        [
            thm,
            thl,
            0.6 * np.cos(2.0 * t),
            0.5 * np.cos(2.0 * t - 0.3),
            -1.2 * np.sin(2.0 * t),
            -1.0 * np.sin(2.0 * t - 0.3),
        ]
    )
    decay = np.exp(-t / 0.08)[:, None]
    z_est = z_true + 0.05 * decay * np.ones((1, 6)) + 1e-3 * rng.standard_normal(z_true.shape)

    windows, f_true, f_est = _step_faults(t, rng)
    y = z_true[:, :3] + 1e-3 * rng.standard_normal((n_samples, 3))
    y[:, 1] += f_true[:, 1]
    y_est = z_est[:, :3].copy()
    y_est[:, 1] += f_est[:, 1]
    drops = rng.choice(n_samples, size=max(3, n_samples // 50), replace=False)
    y[drops, rng.integers(0, 3, size=drops.size)] = np.nan

    return RunRecord(
        t=t,
        u=u,
        z_true=z_true,
        z_est=z_est,
        f_true=f_true,
        f_est=f_est,
        y=y,
        y_est=y_est,
        mu_true=_weights(thl),
        mu_est=_weights(z_est[:, 1]),
        qpos=np.column_stack([thm, thl - thm]),
        state_names=STATE_NAMES,
        state_units=STATE_UNITS,
        fault_names=("fa", "fs"),
        fault_units=("V", "rad"),
        output_names=("motor_angle", "link_angle", "motor_velocity"),
        input_names=("u",),
        windows=windows,
        meta={
            "scenario": "synthetic",
            "scenario_file": "scenarios/synthetic.toml",
            "method": method,
            "beta": 0.9,
            "gains": {"W_1": [[0.1, 0.2], [0.3, 0.4]], "W_2": [[0.5, 0.6], [0.7, 0.8]]},
            "pass": True,
            "seed": seed,
        },
    )


def slim(record: RunRecord) -> RunRecord:
    """The same run cut to one state and one fault: few figures, for fast report tests."""
    return dataclasses.replace(
        record,
        z_true=record.z_true[:, :1],
        z_est=record.z_est[:, :1],
        f_true=record.f_true[:, :1],
        f_est=record.f_est[:, :1],
        state_names=record.state_names[:1],
        state_units=record.state_units[:1],
        fault_names=record.fault_names[:1],
        fault_units=record.fault_units[:1],
        windows=[w for w in record.windows if w.name == record.fault_names[0]],
    )


#: A two-rule descriptor T-S model file (observer/io.py) for `testbed synth --model`.
OWN_MODEL = """sample_time = 0.01
state_names = ["x1", "x2", "a"]
E = [[1,0,0],[0,1,0],[0,0,0]]
A = [[[0.9,0.1,0.05],[0,0.8,0.1],[0.3,0.1,-1]], [[0.9,0.1,0.05],[0,0.7,0.1],[0.2,0.1,-1]]]
B = [[0],[1],[0.5]]
C = [[1,0,0],[0,1,0]]
Fa = [[0],[1],[0.5]]
Fs = [[0],[1]]
fault_names = ["fa", "fs"]
"""


#: Reference: docs/method.md section 8 (T = 0.012 s; every entry the seed prints follows).
REFERENCE = {
    "motor_inertia": 3.7e-3,
    "link_inertia": 9.3e-3,
    "stiffness": 0.18,
    "damping": 4.6e-2,
    "gear": 0.08,
    "mass": 0.21,
    "com_distance": 0.155,
    "gravity": 9.81,
    "link_damping": 0.0,
}
