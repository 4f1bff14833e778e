"""The robot filters' shared pieces: the augmented state, its linearisation, and the noise rule.

Both baselines (:mod:`~testbed.estimators.ekf`, :mod:`~testbed.estimators.kalman`)
estimate ``x = [thm, thl, wm, wl, fa, (fs)]`` (:class:`RobotFilterSetup`) with the same
``Q`` and ``R``, from their noise settings (:class:`NoiseSettings`): a shipped tuned
settings file's when there is one (:mod:`~testbed.estimators.presets`), else the rule
below; ``ekf_rule`` and ``kalman_rule`` always run on the rule.

Noise rule (the untuned defaults, one rule for every scenario)
--------------------------------------------------------------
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

import dataclasses
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from observer.numeric_cache import cached_expm
from testbed.estimators.base import EstimatorBase, EstimatorContext, EstimatorError, Tunable
from testbed.estimators.presets import source_name, tuned_settings
from testbed.robot.parameters import RobotParameters

__all__ = [
    "FAULT_WALK_STD",
    "INITIAL_STD",
    "MEASUREMENT_FLOOR_STD",
    "NOISE_TUNABLES",
    "RULE",
    "TORQUE_NOISE_STD_NM",
    "FilterEstimator",
    "NoiseSettings",
    "RobotFilterSetup",
    "filter_setup",
]


#: Floor of every measurement's std (rad or rad/s), so that ``R > 0`` without noise.
MEASUREMENT_FLOOR_STD = 1e-5
#: Std of the unmodelled torque on each joint (N m), held over a sample.
TORQUE_NOISE_STD_NM = 1e-3
#: Per-sample std of the faults' random-walk increments.
FAULT_WALK_STD = {"fa": 1e-2, "fs": 1e-3}
#: Initial std of ``[thm, thl, wm, wl, fa, fs]``.
INITIAL_STD = (0.1, 0.1, 1.0, 1.0, 1.0, 0.1)

_N_MECH = 4  # [thm, thl, wm, wl]


@dataclass(frozen=True)
class NoiseSettings:
    """The filters' noise settings (keyword settings of ``ekf`` and ``kalman``).

    The defaults are the rule of the module docstring.

    Attributes
    ----------
    motor_torque_std, link_torque_std : float
        Std of the unmodelled torque on the motor and on the link (N m), held over a sample.
    fa_walk_std, fs_walk_std : float
        Per-sample std of the faults' random-walk increments (V, rad).
    measurement_floor_std : float
        Floor of every channel's measurement std (the channel's SI unit), ``> 0``.
    initial_std : tuple of float
        Initial std of ``[thm, thl, wm, wl, fa, fs]`` (the EKF's ``P_{0|-1}``).
    """

    motor_torque_std: float = TORQUE_NOISE_STD_NM
    link_torque_std: float = TORQUE_NOISE_STD_NM
    fa_walk_std: float = FAULT_WALK_STD["fa"]
    fs_walk_std: float = FAULT_WALK_STD["fs"]
    measurement_floor_std: float = MEASUREMENT_FLOOR_STD
    initial_std: tuple[float, ...] = INITIAL_STD

    def __post_init__(self) -> None:
        for name in ("motor_torque_std", "link_torque_std", "fa_walk_std", "fs_walk_std",
                     "measurement_floor_std"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) \
                    or not np.isfinite(value) or value < 0:
                raise ValueError(f"{name}: a finite number >= 0, got {value!r}")
        if self.measurement_floor_std <= 0:
            raise ValueError("measurement_floor_std: must be > 0 (R > 0 without noise)")
        std = tuple(float(v) for v in self.initial_std)
        if len(std) != 6 or not all(np.isfinite(v) and v >= 0 for v in std):
            raise ValueError(f"initial_std: six finite numbers >= 0 ([thm, thl, wm, wl, fa, "
                             f"fs]), got {self.initial_std!r}")
        object.__setattr__(self, "initial_std", std)


#: The rule's settings (the defaults).
RULE = NoiseSettings()

#: The ranges ``testbed tune`` searches for the filters' noise settings (log-scaled).
NOISE_TUNABLES = {
    "motor_torque_std": (1e-6, 1e-1),
    "link_torque_std": (1e-6, 1e-1),
    "fa_walk_std": (1e-5, 1.0),
    "fs_walk_std": (1e-6, 1e-1),
    "measurement_floor_std": (1e-7, 1e-2),
}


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


def _linear_continuous(params: RobotParameters) -> tuple[np.ndarray, np.ndarray]:
    """``A_c`` (4x4) and the input column ``B_c`` (4,) of the model linearised at 0."""
    jac = _mech_jacobian(params, np.zeros(_N_MECH))
    return jac[:, :_N_MECH], jac[:, _N_MECH]


def _zoh(a_c: np.ndarray, b_c: np.ndarray, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation ``(expm(A_c T), int_0^T expm(A_c s) ds B_c)``."""
    n, m = b_c.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a_c, b_c
    phi = cached_expm(big * T)
    return phi[:n, :n], phi[:n, n:]


def _process_cov(params: RobotParameters, setup: RobotFilterSetup,
                 noise: NoiseSettings = RULE) -> np.ndarray:
    """``Q`` of the noise settings (augmented state); the rule by default."""
    a_c, _ = _linear_continuous(params)
    torque_in = np.zeros((_N_MECH, 2))
    torque_in[2, 0] = 1.0 / params.motor_inertia
    torque_in[3, 1] = 1.0 / params.link_inertia
    _, gamma = _zoh(a_c, torque_in, setup.sample_time)
    Q = np.zeros((setup.n_state, setup.n_state))
    std_m, std_l = noise.motor_torque_std, noise.link_torque_std
    if std_m == std_l:  # the rule's arithmetic, bit for bit
        Q[:_N_MECH, :_N_MECH] = std_m**2 * gamma @ gamma.T
    else:
        scaled = gamma * np.array([std_m, std_l])
        Q[:_N_MECH, :_N_MECH] = scaled @ scaled.T
    Q[_N_MECH, _N_MECH] = noise.fa_walk_std ** 2
    if setup.n_faults == 2:
        Q[_N_MECH + 1, _N_MECH + 1] = noise.fs_walk_std ** 2
    return Q


def _measurement_cov(setup: RobotFilterSetup,
                     noise: NoiseSettings = RULE) -> np.ndarray:
    """``R``: ``sigma^2 + q^2/12 + r_0^2`` per channel (``r_0``: the measurement floor)."""
    var = (np.asarray(setup.noise_std, float) ** 2 + np.asarray(setup.quantisation, float) ** 2
           / 12.0 + noise.measurement_floor_std**2)
    return np.diag(var)


def filter_setup(context: EstimatorContext) -> RobotFilterSetup:
    """The filters' sampling and sensors from an estimator's context."""
    return RobotFilterSetup(float(context.sample_time), tuple(context.outputs),
                            context.sensor_fault_output,
                            np.asarray(context.noise_std, float),
                            np.asarray(context.quantisation, float))


class FilterEstimator(EstimatorBase):
    """What the EKF and the Kalman filter share: their noise settings (:class:`NoiseSettings`)
    and their initial estimate.

    A setting left out takes its default: the class's tuned settings file
    (:func:`~testbed.estimators.presets.tuned_settings` of :attr:`preset`) when it exists,
    else the rule of the module docstring (:data:`RULE`).

    Parameters
    ----------
    context : EstimatorContext
    motor_torque_std, link_torque_std, fa_walk_std, fs_walk_std, measurement_floor_std,
    initial_std :
        As in :class:`NoiseSettings`; ``None``: the default.

    Attributes
    ----------
    noise : NoiseSettings
        The settings the filter runs with.
    settings_source : str
        ``"rule"`` or the tuned file's name (package-relative when shipped,
        :func:`~testbed.estimators.presets.source_name`; plus ``" + given"`` when settings
        were given).

    Raises
    ------
    ValueError
        A setting out of its domain (the registry names the field).
    EstimatorError
        A tuned file that cannot be used (named).
    """

    tunables: ClassVar[Mapping[str, Tunable]] = {
        key: Tunable(low, high, log=True) for key, (low, high) in NOISE_TUNABLES.items()}
    #: The tuned settings file's name (``tuned/<preset>.toml``); None: always the rule.
    preset: ClassVar[str | None] = None

    def __init__(self, context: EstimatorContext, *,
                 motor_torque_std: float | None = None, link_torque_std: float | None = None,
                 fa_walk_std: float | None = None, fs_walk_std: float | None = None,
                 measurement_floor_std: float | None = None,
                 initial_std: Sequence[float] | None = None) -> None:
        super().__init__(context)
        given = {"motor_torque_std": motor_torque_std, "link_torque_std": link_torque_std,
                 "fa_walk_std": fa_walk_std, "fs_walk_std": fs_walk_std,
                 "measurement_floor_std": measurement_floor_std, "initial_std": initial_std}
        defaults, source = self.default_settings()
        merged = {k: defaults[k] if v is None else v for k, v in given.items()}
        merged["initial_std"] = tuple(merged["initial_std"])
        self.noise = NoiseSettings(**merged)
        given_any = any(v is not None for v in given.values())
        self.settings_source = source + (" + given" if given_any else "")
        self.setup = filter_setup(context)
        self.x_initial = np.asarray(context.initial_estimate, dtype=float).copy()
        self._x = self.x_initial.copy()
        self._build()

    @property
    def effective_settings(self) -> dict:
        """Every noise setting the filter runs with (for the summary)."""
        out = dataclasses.asdict(self.noise)
        out["initial_std"] = list(out["initial_std"])
        return out

    @classmethod
    def default_settings(cls) -> tuple[dict, str]:
        """The defaults of every setting, and where they come from (``"rule"`` or the
        tuned file's :func:`~testbed.estimators.presets.source_name`)."""
        defaults = dataclasses.asdict(RULE)
        if cls.preset is None:
            return defaults, "rule"
        tuned, _, path = tuned_settings(cls.preset)
        if path is None:
            return defaults, "rule"
        for key in tuned:
            if key not in defaults:
                raise EstimatorError(f"{path}: settings.{key}: unknown setting of "
                                     f"{cls.preset}; expected one of {sorted(defaults)}")
        return {**defaults, **tuned}, source_name(path)

    def _build(self) -> None:
        """Build the filter from ``self.noise`` and ``self.setup`` (subclasses)."""
        raise NotImplementedError
