"""What a simulation of the plant produces, one row per sample: :class:`PlantTrace`.

Both producers share it: the open-loop run (:func:`testbed.run.simulate.simulate`) and
the closed loop of a ``[control]`` scenario (:class:`testbed.control.closed_loop.LoopTrace`
is a ``PlantTrace`` with the controller's signals added).  The estimators and the record
read only these fields.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from testbed.plant.signals import FaultSchedule

__all__ = ["PlantTrace"]


@dataclass
class PlantTrace:
    """What a simulation produced, one row per sample (see :class:`RunRecord`).

    Attributes
    ----------
    t : (N,) sample times ``t_k = k T``.
    u : (N, 1) the input the estimators are told (the voltage sent to the motor).
    z_true : (N, n) the plant's descriptor state ``z_k`` (eq. 43).
    y : (N, p) the outputs as delivered (noise, faults, quantisation, NaN for a drop).
    f_true : (N, n_f) the injected faults.
    qpos : (N, nq) MuJoCo's joint positions.
    faults : FaultSchedule
    warnings : list of str
        MuJoCo's warnings over the run.
    simulate_s : float
        Wall-clock seconds of the simulation.
    noise_std, quantisation : (p,) the sensors' noise and quantisation step.
    path : str
        ``"rollout"`` or ``"loop"``: which simulation path ran.
    """

    t: np.ndarray
    u: np.ndarray
    z_true: np.ndarray
    y: np.ndarray
    f_true: np.ndarray
    qpos: np.ndarray
    faults: FaultSchedule
    warnings: list[str]
    simulate_s: float
    noise_std: np.ndarray
    quantisation: np.ndarray
    path: str = "loop"  # "rollout" or "loop": which of simulate's two paths ran
