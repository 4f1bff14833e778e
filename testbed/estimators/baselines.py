"""The robot's baseline estimators (EKF and steady-state Kalman), run offline on a record.

The closed loop does not depend on any estimate (the PD law uses measurements), so the
baselines run *after* the loop on exactly the sampled ``u`` (N, 1) and ``y`` (N, p) the
fuzzy observer saw, NaN marking a dropped sample.  Both are built from the
:class:`~testbed.robot_model.RobotParameters` of the observer's *nominal* model, never from
the (possibly perturbed) plant, and estimate the augmented state
``x = [thm, thl, wm, wl, fa, (fs)]`` (the layout of ``X1`` in eq. (14)-(16)).

Same information for every estimator: the estimate scored at sample ``k`` is the one-step
prediction ``x_{k|k-1}`` from the outputs ``y_0 .. y_{k-1}`` (the fuzzy observer's
``X1h_k``, eq. (17), has used the same).  A dropped sample is a pure prediction.

The filters are :mod:`testbed.estimators.ekf` and :mod:`testbed.estimators.kalman`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from testbed.estimators.base import EstimatorTrace, time_estimator
from testbed.estimators.ekf import robot_ekf
from testbed.estimators.kalman import robot_kalman
from testbed.estimators.noise_rule import (
    _N_MECH,
    INITIAL_STD,
    RobotFilterSetup,
    _linear_continuous,
)
from testbed.robot.parameters import RobotParameters
from testbed.robot.ts_model import continuous_dynamics

__all__ = [
    "BASELINES",
    "run_baselines",
]


#: The baselines a scenario may ask for.
BASELINES = ("ekf", "kalman")


def _accelerations(params: RobotParameters, mech: np.ndarray, u: np.ndarray, fa: np.ndarray,
                   linear: bool) -> np.ndarray:
    if linear:
        a_c, b_c = _linear_continuous(params)
        return mech @ a_c[2:].T + (u[:, 0] + fa)[:, None] * b_c[2:]
    return continuous_dynamics(params, mech, u[:, 0], fa)[:, 2:]


def run_baselines(names: Sequence[str], t, u, y, params: RobotParameters, *,
                  outputs: Sequence[str], sensor_fault_output: str | None,
                  noise_std, quantisation, sample_time: float,
                  initial_estimate=None) -> dict[str, EstimatorTrace]:
    """Run the named baselines on a record's ``u`` and ``y``.

    Parameters
    ----------
    names : sequence of str
        Any of :data:`BASELINES`.
    t : (N,) sample times (only its length is used).
    u : (N, 1) the input applied over each sample (before the actuator fault).
    y : (N, p) the outputs the fuzzy observer saw (NaN: dropped).
    params : RobotParameters
        The observer's *nominal* model.
    outputs, sensor_fault_output :
        As in the scenario's ``[sampling]``.
    noise_std, quantisation : (p,) per output channel (0 when not set).
    sample_time : float
    initial_estimate : (4 + nf,), optional
        ``x_{0|-1}``, the fuzzy observer's initial ``X1h_0``; zero by default.

    Returns
    -------
    dict
        ``name -> EstimatorTrace``, in the order of ``names``.

    Raises
    ------
    ValueError
        An unknown baseline name.
    """
    unknown = [n for n in names if n not in BASELINES]
    if unknown:
        raise ValueError(f"baselines: unknown name(s) {unknown}; expected some of {BASELINES}")
    setup = RobotFilterSetup(float(sample_time), tuple(outputs), sensor_fault_output,
                             np.asarray(noise_std, float), np.asarray(quantisation, float))
    n = setup.n_state
    x0 = np.zeros(n) if initial_estimate is None else np.asarray(initial_estimate, float)
    u = np.asarray(u, dtype=float).reshape(len(t), -1)
    traces = {}
    for name in names:
        if name == "ekf":
            ekf = robot_ekf(params, setup)
            P0 = np.diag(np.asarray(INITIAL_STD[:n]) ** 2)
            traj, cost = time_estimator(lambda ekf=ekf, P0=P0: ekf.run(u, y, x0, P0), len(t))
        else:
            kf = robot_kalman(params, setup)
            traj, cost = time_estimator(lambda kf=kf: kf.run(u, y, x0), len(t))
        mech, faults = traj.x_pred[:, :_N_MECH], traj.x_pred[:, _N_MECH:]
        acc = _accelerations(params, mech, u, faults[:, 0], linear=name == "kalman")
        traces[name] = EstimatorTrace(name=name, z_est=np.concatenate([mech, acc], axis=1),
                                      f_est=faults, y_pred=traj.y_pred,
                                      cost_per_sample_us=cost)
    return traces
