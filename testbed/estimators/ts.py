"""The T-S observer as one of a run's estimators: observer (17) behind the estimator protocol.

:class:`TSObserver` (the registry's ``ts``) runs :class:`observer.FuzzyObserver` with the
premise from the estimate (:func:`testbed.robot.premise.premise_from_estimate` on the
context's sector) or, with
given ``weights`` (the scenario's ``observer.premise = "measured"``), those weights.  Its
gains are given (the run's design, or a user's) or designed from its settings by
:func:`design_gains`, the one place the robot's LMI design is called.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import ClassVar

import numpy as np

from observer import FuzzyObserver, SynthesisResult, augmented_model
from observer.cache import cached_synthesize
from observer.decomposition import AugmentedModel
from observer.estimator import ObserverTrajectory
from testbed.errors import BadInputError
from testbed.estimators.base import EstimatorBase, EstimatorContext, EstimatorFailure, Tunable
from testbed.estimators.compiled import use_ts_loop
from testbed.estimators.noise_rule import NOISE_TUNABLES, filter_setup
from testbed.estimators.ts_options import synthesis_options
from testbed.robot.certificates import method_data
from testbed.robot.premise import premise_mismatch_lipschitz, sector_premise
from testbed.robot.ts_model import robot_ts_model
from testbed.scenario.schema import KalmanGainsConfig, SeparationConfig

__all__ = [
    "GAINS_KEY",
    "TSObserver",
    "design_gains",
    "given_gains",
    "load_gains",
    "narrow_sector_check",
]

#: The key of the gains ``W_i`` (q, n1, p) in a gains file (``observer.gains``).
GAINS_KEY = "gains"


def load_gains(path: Path, aug: AugmentedModel) -> np.ndarray:
    """The gains ``W_i`` of an ``.npz`` file: key ``gains``, shape ``(q, n1, p)``, finite.

    Raises
    ------
    BadInputError
        No such file, not an ``.npz``, no key ``gains`` or another key, wrong shape or
        dtype, NaN or inf (one line naming the file and the key).
    """
    path = Path(path)
    if not path.is_file():
        raise BadInputError(f"{path}: no such gains file")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise BadInputError(f"{path}: not an .npz file of arrays: {exc}") from None
    if GAINS_KEY not in arrays:
        raise BadInputError(f"{path}: {GAINS_KEY}: missing (the gains W_i, shape "
                            f"{(aug.q, aug.n1, aug.p)})")
    extra = sorted(set(arrays) - {GAINS_KEY})
    if extra:
        raise BadInputError(f"{path}: {extra[0]}: unknown key (a gains file holds "
                            f"{GAINS_KEY!r} only)")
    W = arrays[GAINS_KEY]
    if W.dtype.kind not in "fiu":
        raise BadInputError(f"{path}: {GAINS_KEY}: expected real numbers, got {W.dtype}")
    if W.shape != (aug.q, aug.n1, aug.p):
        raise BadInputError(f"{path}: {GAINS_KEY}: expected shape {(aug.q, aug.n1, aug.p)} "
                            f"(rules, [states, faults], outputs), got {W.shape}")
    if not np.isfinite(W).all():
        raise BadInputError(f"{path}: {GAINS_KEY}: NaN or inf")
    return W.astype(float)


def given_gains(aug: AugmentedModel, gains: np.ndarray, *, source: str, beta: float,
                margin: float, relaxation: str) -> SynthesisResult:
    """A :class:`SynthesisResult` for gains that were given, not synthesised.

    ``method`` is ``"given"``, ``feasible`` True (an observer exists; what is proven about
    it is the run's certificate, :func:`observer.certify.certified_decay`), and
    ``achieved_decay`` the largest spectral radius of ``Qt_j - W_j Tt_h`` (eq. 28).
    """
    from observer.diagnosis import psi_spectral_radii  # with its assumptions: given gains only

    psi = psi_spectral_radii(aug, gains)
    return SynthesisResult(method="given", beta=beta, margin=margin, relaxation=relaxation,
                           feasible=True, status="given", solver="none", gains=gains,
                           psi_radii=psi, achieved_decay=float(psi.max()),
                           findings=[f"gains given in {source} (not synthesised): what is "
                                     "proven about them is the run's certificate"])


def design_gains(aug: AugmentedModel, *, method: str = "decay", beta: float = 0.9,
                 margin: float = 1e-4, relaxation: str = "none",
                 region_rad: float = math.pi / 2, link_angle_bound_rad: float = 0.02,
                 plant: Mapping | None = None, extra: Mapping | None = None
                 ) -> SynthesisResult:
    """The LMI synthesis of the observer's gains on the robot (``observer.synthesize``,
    through the on-disk cache :func:`observer.cache.cached_synthesize`: a design already
    solved for the same matrices and settings is read, not solved).

    ``lipschitz``: the premise mismatch's constant on ``|thl| <= link_angle_bound_rad``;
    ``meanvalue``: the mean-value vertices on ``region_rad``; ``robust``: ``plant``, the
    parameter box's plant vertices (required); ``separation``, ``kalman_gains``:
    ``extra``, their ``options`` (and ``vertices``) from the scenario
    (:func:`testbed.estimators.ts_options.synthesis_options`).

    Raises
    ------
    BadInputError
        A method the model does not support (its message names the problem).
    """
    ell = None
    if method == "lipschitz":
        ell = premise_mismatch_lipschitz(aug, link_angle_bound_rad)
    extra = {**method_data(aug, method, region_rad), **(extra or {})}
    if method == "robust":
        if plant is None:
            raise BadInputError("method 'robust' needs the parameter box's plant vertices")
        extra["plant"] = plant
    return cached_synthesize(aug, method=method, beta=beta, margin=margin,
                             relaxation=relaxation, lipschitz_constant=ell, **extra)


def narrow_sector_check(method: str, sector_rad: float, *, mean_value: bool = False) -> None:
    """Refuse the methods derived for the rules ``rho = 0, 1`` on a narrower sector.

    ``meanvalue``, ``lipschitz`` and ``separation`` with its mean-value vertices
    (:mod:`testbed.robot.certificates`, :func:`testbed.robot.premise.premise_mismatch_lipschitz`)
    assume the rules of the sector ``|thl| <= pi`` (``mean_value``: separation's setting).

    Raises
    ------
    BadInputError
        One line naming ``model.sector_rad``.
    """
    if sector_rad == math.pi:
        return
    mean_value = method == "separation" and mean_value
    if method in ("meanvalue", "lipschitz") or mean_value:
        raise BadInputError(f"model.sector_rad = {sector_rad:g}: method {method!r} "
                            f"{'with mean_value ' if mean_value else ''}is derived for the "
                            "rules rho = 0, 1 of |thl| <= pi only; leave sector_rad out or "
                            "use decay, l2, noise or kalman_gains")


class TSObserver(EstimatorBase):
    """The fuzzy observer (17) as the estimator ``ts``.

    Parameters
    ----------
    context : EstimatorContext
    gains : (q, n1, p) array, optional
        ``W_i``; default: designed by :func:`design_gains` from the settings below.
    weights : (N, q) array, optional
        Measured-premise mode: the rule weights per sample (not the estimate's).
    method, beta, margin, relaxation, region_rad, link_angle_bound_rad :
        The design's settings (``[observer]``), used when ``gains`` is not given.
    discretisation : str, optional
        ``"euler"`` or ``"zoh"``: the rules of a model rebuilt from the context's
        parameters; default: the context's model as it is.
    separation, kalman_gains : mapping, optional
        The weights of those methods (the keys of ``[observer.separation]`` and
        ``[observer.kalman_gains]``, :mod:`testbed.estimators.ts_options`).

    Raises
    ------
    EstimatorFailure
        No gains given and the synthesis is infeasible.
    """

    name = "ts"
    #: ``<table>.<key>``: the key of the table setting ``<table>`` (``[observer.<table>]``),
    #: tuned only in the trials whose ``method`` is ``<table>`` (testbed/tune/space.py).
    tunables: ClassVar[Mapping[str, Tunable]] = {
        "method": Tunable(choices=("decay", "l2", "meanvalue", "noise", "separation",
                                   "kalman_gains")),
        "beta": Tunable(0.5, 0.995),
        "discretisation": Tunable(choices=("euler", "zoh")),
        "separation.cross": Tunable(0.1, 10.0, log=True),
        "separation.speed": Tunable(1e-3, 10.0, log=True),
        "separation.noise": Tunable(1e-4, 1.0, log=True),
        "kalman_gains.alpha": Tunable(0.85, 1.0),
        **{f"kalman_gains.{key}": Tunable(low, high, log=True)
           for key, (low, high) in NOISE_TUNABLES.items()},
    }

    def __init__(self, context: EstimatorContext, *, gains=None, weights=None,
                 method: str = "decay", beta: float = 0.9, margin: float = 1e-4,
                 relaxation: str = "none", region_rad: float = math.pi / 2,
                 link_angle_bound_rad: float = 0.02, discretisation: str | None = None,
                 separation: Mapping | None = None, kalman_gains: Mapping | None = None
                 ) -> None:
        super().__init__(context)
        model = context.model
        if discretisation is not None and discretisation != context.discretisation:
            model = robot_ts_model(context.params, sample_time=context.sample_time,
                                   outputs=context.outputs,
                                   sensor_fault_output=context.sensor_fault_output,
                                   actuator_fault=True, discretisation=discretisation,
                                   sector_rad=context.sector_rad)
        self.aug = augmented_model(model)
        if gains is None:
            narrow_sector_check(method, context.sector_rad,
                                mean_value=SeparationConfig(**(separation or {})).mean_value)
            extra = synthesis_options(
                method, self.aug, filter_setup(context), context.params,
                separation=SeparationConfig(**(separation or {})),
                kalman_gains=KalmanGainsConfig(**(kalman_gains or {})), region_rad=region_rad)
            result = design_gains(self.aug, method=method, beta=beta, margin=margin,
                                  relaxation=relaxation, region_rad=region_rad,
                                  link_angle_bound_rad=link_angle_bound_rad, extra=extra)
            if not result.feasible:
                raise EstimatorFailure(f"ts: synthesis infeasible: {result.reason}")
            gains = result.gains
        self.observer = FuzzyObserver(self.aug, gains, sector_premise(context.sector_rad))
        #: ``"compiled"`` or ``"numpy"``: the loop :meth:`run` uses (weights from the estimate)
        self.loop = use_ts_loop(self.observer) if weights is None else "numpy"
        self.weights = None if weights is None else np.asarray(weights, dtype=float)
        self.trajectory: ObserverTrajectory | None = None
        self._x = np.asarray(context.initial_estimate, dtype=float).copy()
        self._k = 0

    def reset(self) -> np.ndarray:
        """``X1h_0``: the context's initial estimate."""
        self._x = np.asarray(self.context.initial_estimate, dtype=float).copy()
        self._k = 0
        return self._x.copy()

    def step(self, u_k: np.ndarray, y_k: np.ndarray) -> np.ndarray:
        """One step of eq. (17): ``X1h_{k+1}`` from ``X1h_k``, ``u_k`` and ``y_k``."""
        mu = None if self.weights is None else self.weights[self._k]
        self._x = self.observer.step(self._x, u_k, y_k, mu)[0]
        self._k += 1
        return self._x.copy()

    def run(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Rows ``X1h_k`` over the record (:meth:`observer.FuzzyObserver.run`); the whole
        trajectory (``X2h``, ``yh``, the weights) is kept in :attr:`trajectory`."""
        self.trajectory = self.observer.run(u, y, self.context.initial_estimate,
                                            self.weights)
        return self.trajectory.x1

    def descriptor(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``z = [Z1h; X2h]`` and ``yh`` of eq. (17) for rows ``x`` (those of the last
        :meth:`run` when ``x`` is its output, else recomputed step by step)."""
        traj, r = self.trajectory, self.aug.r
        if traj is not None and x is traj.x1:
            return np.concatenate([x[:, :r], traj.x2], axis=1), traj.y
        x2 = np.empty((x.shape[0], self.aug.Mt.shape[1]))
        yh = np.empty((x.shape[0], self.aug.p))
        nan_y = np.full(self.aug.p, np.nan)
        for k in range(x.shape[0]):
            mu = None if self.weights is None else self.weights[k]
            _, x2[k], yh[k], _ = self.observer.step(x[k], u[k], nan_y, mu)
        return np.concatenate([x[:, :r], x2], axis=1), yh
