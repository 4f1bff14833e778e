"""The robot's extended Kalman filter on the nonlinear ODE (a baseline of the T-S observer).

Extended Kalman filter (:class:`observer.filters.ExtendedKalmanFilter`) on the
nonlinear ODE of docs/method.md section 8, stepped over ``T`` with the input held by
classical RK4 with :data:`RK4_SUBSTEPS` substeps (one-step error below 1e-9 relative
to an adaptive reference at ``rtol = 1e-12`` on the robot, see the tests); its
Jacobian is the exact derivative of that RK4 map (the stages differentiated by the
chain rule, checked against central differences).  :func:`rk4_step` is the reference;
the filter steps with :class:`~testbed.estimators.ekf_transition.RobotTransition`, the
same map in scalars (the state bit for bit, the Jacobian to rounding).

Its ``Q`` and ``R`` are those of :mod:`testbed.estimators.noise_rule` (the rule by
default; :class:`EKF`'s keyword settings change them).  :class:`EKF` is the estimator
``ekf`` of the registry (:mod:`testbed.estimators.registry`).
"""

from __future__ import annotations

import math

import numpy as np

from observer.filters import ExtendedKalmanFilter
from testbed.estimators.compiled import use_ekf_loop
from testbed.estimators.ekf_transition import RobotTransition
from testbed.estimators.noise_rule import (
    _N_MECH,
    RULE,
    FilterEstimator,
    NoiseSettings,
    RobotFilterSetup,
    _measurement_cov,
    _mech_jacobian,
    _process_cov,
)
from testbed.robot.parameters import STATE_NAMES, RobotParameters
from testbed.robot.ts_model import continuous_dynamics

__all__ = [
    "EKF",
    "RK4_SUBSTEPS",
    "EKFRule",
    "rk4_step",
    "robot_ekf",
]


#: RK4 substeps per sample for the EKF's transition (T / 4 = 3 ms at T = 12 ms).
RK4_SUBSTEPS = 4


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


def robot_ekf(params: RobotParameters, setup: RobotFilterSetup,
              noise: NoiseSettings = RULE) -> ExtendedKalmanFilter:
    """The robot's EKF on ``[thm, thl, wm, wl, fa, (fs)]`` (module docstring), with the
    ``Q`` and ``R`` of ``noise`` (default: the rule)."""
    # rk4_step's map in scalars (the state bit for bit, the Jacobian to rounding)
    transition = RobotTransition(params, setup.sample_time, setup.n_state, RK4_SUBSTEPS)
    if any(o.endswith("acceleration") for o in setup.outputs):
        def output(x, u):
            return _output_rows(params, setup, x, float(u[0]))
    else:  # y linear in x: one constant H (the filter's one-pass sample)
        output = _output_rows(params, setup, np.zeros(setup.n_state), 0.0)[1]

    return ExtendedKalmanFilter(transition, output, _process_cov(params, setup, noise),
                                _measurement_cov(setup, noise), n_inputs=1)


class EKF(FilterEstimator):
    """The robot's EKF (:func:`robot_ekf`) behind the estimator protocol: ``ekf``.

    Settings: those of :class:`~testbed.estimators.noise_rule.FilterEstimator`;
    ``P_{0|-1} = diag(initial_std)^2``.  :meth:`run` is the filter's own loop
    (:meth:`observer.filters.ExtendedKalmanFilter.run`), equal to :meth:`reset` +
    :meth:`step` bit for bit (both run the filter's one-pass sample).
    """

    name = "ekf"
    preset = "ekf"

    def _build(self) -> None:
        """The filter and ``P_{0|-1}`` from the settings."""
        self.filter = robot_ekf(self.context.params, self.setup, self.noise)
        #: ``"compiled"`` or ``"numpy"``: the loop :meth:`run` uses
        self.loop = use_ekf_loop(self.filter, self.filter.transition)
        n = self.setup.n_state
        self.P_initial = np.diag(np.asarray(self.noise.initial_std[:n]) ** 2)
        self._P = self.P_initial.copy()

    def reset(self) -> np.ndarray:
        """``x_{0|-1}`` (the context's initial estimate) and ``P_{0|-1}``."""
        self._x, self._P = self.x_initial.copy(), self.P_initial.copy()
        return self._x.copy()

    def step(self, u_k: np.ndarray, y_k: np.ndarray) -> np.ndarray:
        """Update with ``y_k`` (NaN channels skipped), predict with ``u_k``: one sample of
        the filter's loop (:meth:`observer.filters.ExtendedKalmanFilter.step`)."""
        self._x, self._P = self.filter.step(self._x, self._P, u_k, y_k)
        return self._x.copy()

    def run(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Rows ``x_{k|k-1}`` over the record (the filter's loop)."""
        return self.filter.run(u, y, self.x_initial, self.P_initial).x_pred


class EKFRule(EKF):
    """The EKF on the untuned noise rule whatever tuned file is shipped: ``ekf_rule``."""

    name = "ekf_rule"
    preset = None
