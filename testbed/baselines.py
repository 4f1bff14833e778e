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

``ekf``
    Extended Kalman filter (:class:`observer.filters.ExtendedKalmanFilter`) on the
    nonlinear ODE of docs/method.md section 8, stepped over ``T`` with the input held by
    classical RK4 with :data:`RK4_SUBSTEPS` substeps (one-step error below 1e-9 relative
    to an adaptive reference at ``rtol = 1e-12`` on the robot, see the tests); its
    Jacobian is the exact derivative of that RK4 map (the stages differentiated by the
    chain rule, checked against central differences).
``kalman``
    Steady-state Kalman filter (:class:`observer.filters.SteadyStateKalmanFilter`) of the
    model linearised at ``thl = 0`` (``sin thl ~ thl``), discretised exactly (zero-order
    hold, ``expm``), augmented with the faults; its gain from the DARE.  Its predictor
    ``A (I - K C)`` is Schur stable but far from normal (spectral radius 0.99, 2-norm ~24
    on the robot), so switching it with the open-loop ``A`` on dropped samples can
    diverge: on the robot's own model it stays stable with 10 % of the samples dropped
    and diverges with 20 % (the EKF's time-varying covariance does not).

Noise rule (one rule for every scenario, never tuned per scenario)
------------------------------------------------------------------
* Measurement noise: channel ``j`` has variance ``sigma_j^2 + q_j^2 / 12 + r_0^2``, from
  the scenario's sensor noise std ``sigma_j`` and quantisation step ``q_j`` (uniform
  rounding error), plus a floor ``r_0`` = :data:`MEASUREMENT_FLOOR_STD` (1e-5 in the
  channel's SI unit) that keeps ``R > 0`` for noise-free sensors.
* Process noise on the mechanics: an unmodelled torque on each joint, white, std
  :data:`TORQUE_NOISE_STD_NM` = 1e-3 N m, held over a sample; its covariance is carried
  to ``[thm, thl, wm, wl]`` by the zero-order-hold integral of the model linearised at
  ``thl = 0`` (the same ``Q`` for both filters).
* Faults: random walks with per-sample increments of std :data:`FAULT_WALK_STD`
  (``fa``: 1e-2 V, ``fs``: 1e-3 rad), i.e. 1/30 and 1/50 of the paper scenario's steps.
* Initial covariance: :data:`INITIAL_STD` (0.1 rad, 1 rad/s, 1 V, 0.1 rad) squared on the
  diagonal; the initial estimate is the fuzzy observer's (zero unless
  ``observer.initial_estimate``).
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from observer.filters import ExtendedKalmanFilter, SteadyStateKalmanFilter
from testbed.robot_model import STATE_NAMES, RobotParameters, continuous_dynamics

__all__ = [
    "BASELINES",
    "FAULT_WALK_STD",
    "INITIAL_STD",
    "MEASUREMENT_FLOOR_STD",
    "RK4_SUBSTEPS",
    "TORQUE_NOISE_STD_NM",
    "EstimatorTrace",
    "RobotFilterSetup",
    "kalman_matrices",
    "rk4_step",
    "robot_ekf",
    "robot_kalman",
    "run_baselines",
    "time_estimator",
]

#: The baselines a scenario may ask for.
BASELINES = ("ekf", "kalman")
#: RK4 substeps per sample for the EKF's transition (T / 4 = 3 ms at T = 12 ms).
RK4_SUBSTEPS = 4
#: Floor of every measurement's std (rad or rad/s), so that ``R > 0`` without noise.
MEASUREMENT_FLOOR_STD = 1e-5
#: Std of the unmodelled torque on each joint (N m), held over a sample.
TORQUE_NOISE_STD_NM = 1e-3
#: Per-sample std of the faults' random-walk increments.
FAULT_WALK_STD = {"fa": 1e-2, "fs": 1e-3}
#: Initial std of ``[thm, thl, wm, wl, fa, fs]``.
INITIAL_STD = (0.1, 0.1, 1.0, 1.0, 1.0, 0.1)

_N_MECH = 4  # [thm, thl, wm, wl]


@dataclass
class EstimatorTrace:
    """One estimator's signals over a run, one row per sample ``k`` (prediction k|k-1).

    Attributes
    ----------
    name : str
        ``"ekf"``, ``"kalman"`` or ``"ts"``.
    z_est : (N, 6) descriptor-state estimate ``[thm, thl, wm, wl, am, al]`` (the
        accelerations from the estimate and ``u_k``, as the observer's ``X2h_k``).
    f_est : (N, nf) fault estimates (``fa`` then ``fs``).
    y_pred : (N, p) predicted outputs.
    cost_per_sample_us : float
        Wall-clock time of the filter loop over the record divided by ``N`` (µs).
    """

    name: str
    z_est: np.ndarray
    f_est: np.ndarray
    y_pred: np.ndarray
    cost_per_sample_us: float


@dataclass(frozen=True)
class RobotFilterSetup:
    """What both filters need besides the parameters: sampling and sensors."""

    sample_time: float
    outputs: tuple[str, ...]
    sensor_fault_output: str | None
    noise_std: np.ndarray
    quantisation: np.ndarray

    @property
    def n_faults(self) -> int:
        """1 (``fa``) or 2 (``fa, fs``)."""
        return 1 if self.sensor_fault_output is None else 2

    @property
    def n_state(self) -> int:
        """Length of the augmented state ``[thm, thl, wm, wl, fa, (fs)]``."""
        return _N_MECH + self.n_faults


def _mech_jacobian(params: RobotParameters, x: np.ndarray) -> np.ndarray:
    """``d [wm, wl, am, al] / d [thm, thl, wm, wl, fa]`` at ``x`` (4 x 5)."""
    p = params
    jm, jl = p.motor_inertia, p.link_inertia
    return np.array([
        [0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, 0.0],
        [-p.stiffness / jm, p.stiffness / jm, -p.damping / jm, 0.0, p.gear / jm],
        [p.stiffness / jl, -(p.stiffness + p.mgh * np.cos(x[1])) / jl, 0.0,
         -p.link_damping / jl, 0.0],
    ])


def _rhs(params: RobotParameters, s: np.ndarray, v: float) -> np.ndarray:
    """``continuous_dynamics(params, s, v)`` for one state, in scalars (the RK4 inner loop;
    the tests check both agree)."""
    p = params
    spring = p.stiffness * (s[0] - s[1])
    return np.array([
        s[2],
        s[3],
        (-spring - p.damping * s[2] + p.gear * v) / p.motor_inertia,
        (spring - p.link_damping * s[3] - p.mgh * math.sin(s[1])) / p.link_inertia,
    ])


def rk4_step(params: RobotParameters, x, u: float, fa: float, sample_time: float,
             substeps: int = RK4_SUBSTEPS) -> tuple[np.ndarray, np.ndarray]:
    """Step the robot's ODE over ``T`` with ``u + fa`` held, and the step's Jacobian.

    Parameters
    ----------
    params : RobotParameters
    x : (4,) ``[thm, thl, wm, wl]`` at ``t_k``.
    u, fa : float
        Input and actuator fault, held over the sample.
    sample_time : float
    substeps : int
        Classical RK4 steps of ``T / substeps`` each.

    Returns
    -------
    x_next : (4,)
    jacobian : (4, 5)
        ``d x_next / d [x, fa]``: the exact derivative of the RK4 map (the stages'
        derivatives by the chain rule).
    """
    h = sample_time / substeps
    v = float(u) + float(fa)
    jac = np.zeros((5, 5))  # d [f(x, fa); 0] / d [x, fa]; only the gravity entry varies
    jac[:4] = _mech_jacobian(params, np.zeros(4))
    gravity = params.mgh / params.link_inertia
    base = jac[3, 1] + gravity  # -k / J_l
    # One (5, 6) array [s; fa | d[s; fa]/d[x0; fa]] carries the state and its derivative,
    # so each RK4 stage is one array update for both.
    state = np.zeros((5, 6))
    state[:4, 0] = np.asarray(x, dtype=float)
    state[4, 0] = fa
    state[:, 1:] = np.eye(5)
    slope = np.zeros((5, 6))
    for _ in range(substeps):
        total = np.zeros((5, 6))
        stage = state
        for c, w in ((0.5, 1.0), (0.5, 2.0), (1.0, 2.0), (None, 1.0)):
            jac[3, 1] = base - gravity * math.cos(stage[1, 0])
            slope[:4, 0] = _rhs(params, stage[:4, 0], v)
            slope[:, 1:] = jac @ stage[:, 1:]
            total += w * slope
            if c is not None:
                stage = state + (c * h) * slope
        state = state + (h / 6.0) * total
    return state[:4, 0].copy(), state[:4, 1:].copy()


def _linear_continuous(params: RobotParameters) -> tuple[np.ndarray, np.ndarray]:
    """``A_c`` (4x4) and the input column ``B_c`` (4,) of the model linearised at 0."""
    jac = _mech_jacobian(params, np.zeros(_N_MECH))
    return jac[:, :_N_MECH], jac[:, _N_MECH]


def _zoh(a_c: np.ndarray, b_c: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(expm(A_c T), int_0^T expm(A_c s) ds B_c)``."""
    n, m = b_c.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a_c, b_c
    phi = scipy.linalg.expm(big * T)
    return phi[:n, :n], phi[:n, n:]


def _process_cov(params: RobotParameters, setup: RobotFilterSetup) -> np.ndarray:
    """``Q`` of the module's noise rule (augmented state)."""
    a_c, _ = _linear_continuous(params)
    torque_in = np.zeros((_N_MECH, 2))
    torque_in[2, 0] = 1.0 / params.motor_inertia
    torque_in[3, 1] = 1.0 / params.link_inertia
    _, gamma = _zoh(a_c, torque_in, setup.sample_time)
    Q = np.zeros((setup.n_state, setup.n_state))
    Q[:_N_MECH, :_N_MECH] = TORQUE_NOISE_STD_NM**2 * gamma @ gamma.T
    Q[_N_MECH, _N_MECH] = FAULT_WALK_STD["fa"] ** 2
    if setup.n_faults == 2:
        Q[_N_MECH + 1, _N_MECH + 1] = FAULT_WALK_STD["fs"] ** 2
    return Q


def _measurement_cov(setup: RobotFilterSetup) -> np.ndarray:
    """``R`` of the module's noise rule: ``sigma^2 + q^2/12 + r_0^2`` per channel."""
    var = (np.asarray(setup.noise_std, float) ** 2 + np.asarray(setup.quantisation, float) ** 2
           / 12.0 + MEASUREMENT_FLOOR_STD**2)
    return np.diag(var)


def _output_rows(params: RobotParameters, setup: RobotFilterSetup, x: np.ndarray,
                 u: float) -> tuple[np.ndarray, np.ndarray]:
    """``y = select([thm, thl, wm, wl, am, al]) + Fs fs`` and its Jacobian in ``x``."""
    mech, fa = x[:_N_MECH], x[_N_MECH]
    z = np.concatenate([mech, continuous_dynamics(params, mech, u, fa)[2:]])
    dz = np.zeros((6, setup.n_state))
    dz[:_N_MECH, :_N_MECH] = np.eye(_N_MECH)
    dz[_N_MECH:, : _N_MECH + 1] = _mech_jacobian(params, mech)[2:]
    idx = [STATE_NAMES.index(o) for o in setup.outputs]
    y, H = z[idx], dz[idx]
    if setup.sensor_fault_output is not None:
        col = setup.outputs.index(setup.sensor_fault_output)
        y[col] += x[_N_MECH + 1]
        H[col, _N_MECH + 1] = 1.0
    return y, H


def robot_ekf(params: RobotParameters, setup: RobotFilterSetup) -> ExtendedKalmanFilter:
    """The robot's EKF on ``[thm, thl, wm, wl, fa, (fs)]`` (module docstring)."""
    nf = setup.n_faults

    def transition(x, u):
        mech, phi = rk4_step(params, x[:_N_MECH], float(u[0]), x[_N_MECH], setup.sample_time)
        F = np.eye(setup.n_state)
        F[:_N_MECH, : _N_MECH + 1] = phi
        return np.concatenate([mech, x[_N_MECH:_N_MECH + nf]]), F

    if any(o.endswith("acceleration") for o in setup.outputs):
        def output(x, u):
            return _output_rows(params, setup, x, float(u[0]))
    else:  # y linear in x: one constant H
        H = _output_rows(params, setup, np.zeros(setup.n_state), 0.0)[1]

        def output(x, u):
            return H @ x, H

    return ExtendedKalmanFilter(transition, output, _process_cov(params, setup),
                                _measurement_cov(setup), n_inputs=1)


def kalman_matrices(params: RobotParameters, setup: RobotFilterSetup
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B, C, D)`` of the augmented model linearised at ``thl = 0`` (exact ZOH)."""
    n, nf = setup.n_state, setup.n_faults
    a_c, b_c = _linear_continuous(params)
    phi, gamma = _zoh(a_c, b_c[:, None], setup.sample_time)
    A = np.eye(n)
    A[:_N_MECH, :_N_MECH] = phi
    A[:_N_MECH, _N_MECH] = gamma[:, 0]  # fa adds to u
    B = np.zeros((n, 1))
    B[:_N_MECH] = gamma
    # z = [mech; accel] = G x + g u with accel = A_c[2:] mech + B_c[2:] (u + fa)
    G = np.zeros((6, n))
    G[:_N_MECH, :_N_MECH] = np.eye(_N_MECH)
    G[_N_MECH:, :_N_MECH] = a_c[2:]
    G[_N_MECH:, _N_MECH] = b_c[2:]
    g = np.concatenate([np.zeros(_N_MECH), b_c[2:]])[:, None]
    idx = [STATE_NAMES.index(o) for o in setup.outputs]
    C, D = G[idx].copy(), g[idx].copy()
    if nf == 2:
        C[setup.outputs.index(setup.sensor_fault_output), _N_MECH + 1] = 1.0
    return A, B, C, D


def robot_kalman(params: RobotParameters, setup: RobotFilterSetup) -> SteadyStateKalmanFilter:
    """The robot's steady-state Kalman filter (linearised at ``thl = 0``, exact ZOH)."""
    A, B, C, D = kalman_matrices(params, setup)
    return SteadyStateKalmanFilter(A, B, C, D, _process_cov(params, setup),
                                   _measurement_cov(setup))


def time_estimator(run, n_samples: int) -> tuple[object, float]:
    """Call ``run()`` once and return its result and the wall time per sample (µs)."""
    t0 = time.perf_counter()
    out = run()
    return out, (time.perf_counter() - t0) / max(n_samples, 1) * 1e6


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
