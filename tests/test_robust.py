"""The robust l2 form (issue 9, "robust to the plant"): its model-error coupling is the
disturbance term of the simulated error when the plant is a perturbed robot, and the
fault-estimate bias at steady state stays below kappa |w|."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from observer import FuzzyObserver, augmented_model, lmi_blocks, synthesize
from observer.lmi.decay import closed_loop
from observer.lmi.robust import model_error_coupling
from testbed.errors import BadInputError
from testbed.plant import DEFAULT_MJCF
from testbed.robot.certificates import parameter_box_plant
from testbed.robot.parameters import RobotParameters
from testbed.robot.premise import premise_from_estimate, sector_weights
from testbed.robot.ts_model import robot_ts_model

RANGES = {"stiffness": (0.9, 1.1), "mass": (0.9, 1.1)}


@pytest.fixture(scope="module")
def setup():
    params = RobotParameters.from_mujoco(mujoco.MjModel.from_xml_path(str(DEFAULT_MJCF)))
    aug = augmented_model(robot_ts_model(params))
    plant = parameter_box_plant(params, RANGES)
    res = synthesize(aug, "robust", 0.95, plant=plant)
    assert res.feasible, res.reason
    return params, aug, plant, res


def test_parameter_box_has_every_rule_of_every_corner(setup):
    params, aug, plant, _ = setup
    assert plant["Qt"].shape == (aug.q * 4, aug.n1, aug.n1)
    corner = dataclasses.replace(params, stiffness=params.stiffness * 1.1, mass=params.mass * 0.9)
    want = augmented_model(robot_ts_model(corner)).Qt
    # corners in sorted-name order (mass, stiffness): (0.9, 1.1) is the second corner
    np.testing.assert_array_equal(plant["Qt"][2:4], want)
    with pytest.raises(BadInputError, match="unknown parameter"):
        parameter_box_plant(params, {"springiness": (0.9, 1.1)})


def test_coupling_is_the_simulated_error_disturbance(setup):
    """One step of a perturbed T-S plant (weights from its own link angle) and observer (17)
    on the nominal model (weights from the estimate): e+ = psi e + G w, blended."""
    params, aug, plant, res = setup
    W = res.gains
    pert = robot_ts_model(dataclasses.replace(params, stiffness=params.stiffness * 1.1,
                                              mass=params.mass * 0.9))
    rng = np.random.default_rng(3)
    for _ in range(20):
        z1 = rng.uniform(-1, 1, 4)
        f, u = rng.uniform(-0.3, 0.3, 2), rng.uniform(-1, 1, 1)
        x1 = np.concatenate([z1, f])
        x1h = x1 + rng.normal(size=6) * 0.1
        mu = sector_weights(z1[1])
        zc, z1_next = pert.step(mu, np.concatenate([z1, np.zeros(2)]), u, f[:1], f[1:])
        y = pert.output(mu, zc, u, f[:1], f[1:])
        x1h_next, _, _, muh = FuzzyObserver(aug, W, premise_from_estimate).step(x1h, u, y)
        e, e_next = x1h - x1, x1h_next - np.concatenate([z1_next, f])
        ii, jj, hh = (a.ravel() for a in np.meshgrid([2, 3], range(2), range(2), indexing="ij"))
        weight = np.array([mu[i - 2] * muh[j] * muh[h] for i, j, h in zip(ii, jj, hh,
                                                                          strict=True)])
        values = {"P": np.eye(aug.n1), "L": W}  # P = I: P G = G, P psi = psi
        psi = closed_loop(aug, values, (ii, jj, hh))
        G = model_error_coupling(aug, values, (ii, jj, hh), {"plant": plant})
        w = np.concatenate([x1, u])
        want = np.einsum("k,kab,b->a", weight, psi, e) + np.einsum("k,kab,b->a", weight, G, w)
        # one step on O(10) numbers: 1e-9 absolute
        np.testing.assert_allclose(e_next, want, atol=1e-9)


U_CONST, F_CONST = np.array([0.2]), np.array([0.1, 0.02])


@pytest.fixture(scope="module")
def settled(setup):
    """The perturbed plant (k -10 %, m +10 %) and the robust observer after 72 s of
    constant input and faults (the damped link settles): ``(pert, z1, x1h)``."""
    params, aug, _, res = setup
    pert = robot_ts_model(dataclasses.replace(params, stiffness=params.stiffness * 0.9,
                                              mass=params.mass * 1.1))
    obs = FuzzyObserver(aug, res.gains, premise_from_estimate)
    u, f = U_CONST, F_CONST
    z1, x1h = np.zeros(4), np.zeros(6)
    for _ in range(6000):
        mu = sector_weights(z1[1])
        zc, z1_next = pert.step(mu, np.concatenate([z1, np.zeros(2)]), u, f[:1], f[1:])
        x1h, _, _, _ = obs.step(x1h, u, pert.output(mu, zc, u, f[:1], f[1:]))
        z1 = z1_next
    return pert, z1, x1h


def test_steady_fault_bias_is_below_kappa_w(setup, settled):
    """Constant input and faults, perturbed plant: at steady state |Cz e| <= kappa |w|."""
    _, aug, plant, res = setup
    _, z1, x1h = settled
    u, f = U_CONST, F_CONST
    x1 = np.concatenate([z1, f])
    bias = np.linalg.norm((x1h - x1)[aug.r:])
    w = np.concatenate([x1, u])
    assert 0.0 < bias <= res.kappa * np.linalg.norm(w)
    blocks, _ = lmi_blocks("robust", aug, 0.95, {"P": res.lyapunov["P"],
                                                  "L": res.lyapunov["P"] @ res.gains,
                                                  "kappa2": np.array([[res.kappa**2]])},
                           plant=plant)
    assert np.linalg.eigvalsh(blocks)[:, -1].max() <= -res.margin / 2


def test_steady_state_bias_is_the_simulated_bias(setup, settled):
    """The equilibrium of plant and observer, solved as linear equations (with the
    observer's weights from its estimate by fixed-point iteration), against a long
    simulation: the same fault-estimate bias."""
    from observer.bias import steady_state_bias

    _, aug, _, res = setup
    pert, z1, x1h = settled
    u, f = U_CONST, F_CONST
    simulated = x1h - np.concatenate([z1, f])
    pa = augmented_model(pert)
    plant = {k: getattr(pa, k) for k in ("Qt", "Rt", "Tt", "U")}
    predicted = steady_state_bias(aug, res.gains, plant, sector_weights(z1[1]), u, f,
                                  premise=premise_from_estimate)
    assert np.abs(simulated[aug.r:]).min() > 1e-3  # a real bias, not zero
    # 72 s of a damped transient (slowest pole ~0.999 per step): 1e-6 left
    np.testing.assert_allclose(predicted, simulated, atol=1e-6)
