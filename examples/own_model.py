"""Use the observer on your own descriptor T-S model, without MuJoCo.

Run it with ``python examples/own_model.py``: it builds a small model, designs the
observer's gains, simulates the model with an actuator and a sensor fault, runs the
observer and prints how well the faults are estimated. It exits with status 1 if the
fault estimates have not converged (0 otherwise), so CI runs it as a test.

The model is a damped pendulum driven by a torque ``u`` (a stand-in for your system):

    theta'' = -k theta - c theta' - g sin(theta) + b (u + fa),    y = [theta, theta' + fs]

written as a descriptor system (eq. 1 of the paper) with the state
``z = [theta, omega, alpha]``: two differential variables (angle and velocity, Euler
at ``T``) and one algebraic variable, the acceleration ``alpha``, fixed at every sample
by the algebraic row ``0 = -alpha - (k + g sinc(theta)) theta - c omega + b (u + fa)``.
The only nonlinearity, ``sinc(theta) = sin(theta)/theta``, lies in ``[2/pi, 1]`` on the
sector ``|theta| <= pi/2``; its two ends are the two rules, and

    mu_1 = (sinc(theta) - 2/pi) / (1 - 2/pi),    mu_2 = 1 - mu_1

blend them exactly: the T-S model *is* the (Euler) pendulum on the sector. The same
model is stored in ``examples/pendulum_model.toml`` for ``testbed synth --model`` and
:func:`observer.load_model`.
"""

from __future__ import annotations

import sys

import numpy as np

from observer import (
    DescriptorTSModel,
    FuzzyObserver,
    augmented_model,
    check_assumptions,
    synthesize,
)

T = 0.01             # sample time (s)
K, C, G, B = 2.0, 1.0, 10.0, 1.0   # stiffness, damping, gravity term, input gain
SINC_MIN = 2.0 / np.pi             # sinc(theta) on |theta| <= pi/2
HORIZON_S = 20.0
FA = (3.0, 12.0, 1.0)        # actuator fault: (start s, end s, magnitude in input units)
FS = (6.0, 15.0, -0.2)       # sensor fault on the velocity reading: (start, end, rad/s)
SETTLE_S = 1.0               # the estimate is judged from this long after every change
TOLERANCE = 1e-3             # |fault estimate - fault| allowed after SETTLE_S (see main)


def build_model() -> DescriptorTSModel:
    """The pendulum as a two-rule descriptor T-S model (eq. 1), Euler at ``T``."""
    E = np.diag([1.0, 1.0, 0.0])
    A = np.array([
        [[1.0, T, 0.0], [0.0, 1.0, T], [-(K + G * s), -C, -1.0]] for s in (1.0, SINC_MIN)
    ])
    Bu = np.array([[0.0], [0.0], [B]])           # u enters the algebraic row only
    Cy = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    Fa = Bu                                      # the actuator fault adds to u
    Fs = np.array([[0.0], [1.0]])                # the sensor fault adds to y[1]
    return DescriptorTSModel.from_matrices(
        E, A, Bu, Cy, Fa=Fa, Fs=Fs, sample_time=T,
        state_names=["theta", "omega", "alpha"], input_names=["u"],
        output_names=["theta", "omega"], fault_names=["fa", "fs"],
    )


def rule_weights(theta: float) -> np.ndarray:
    """``[mu_1, mu_2]`` from the angle; outside the sector the nearest end is used."""
    s = np.sinc(theta / np.pi)                   # numpy's sinc is sin(pi x)/(pi x)
    mu1 = np.clip((s - SINC_MIN) / (1.0 - SINC_MIN), 0.0, 1.0)
    return np.array([mu1, 1.0 - mu1])


def premise(x1: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The observer's premise: weights from its own estimate (unmeasured premise, eq. 17).

    ``FuzzyObserver`` calls it at every sample with ``x1``, the augmented estimate
    ``X1h_k = [Z1h_k; fh_k]`` of shape ``(r + n_f,)`` = ``[theta, omega, fa, fs]`` here
    (differential states first, then the faults, in ``fault_names`` order), and ``u``,
    the input ``u_k`` of shape ``(m,)``. It must return ``q`` convex weights.
    """
    return rule_weights(x1[0])


def fault_signals(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The injected actuator and sensor faults, steps on ``[start, end)``."""
    fa = np.where((t >= FA[0]) & (t < FA[1]), FA[2], 0.0)
    fs = np.where((t >= FS[0]) & (t < FS[1]), FS[2], 0.0)
    return fa, fs


def simulate(model: DescriptorTSModel, t: np.ndarray, u: np.ndarray,
             fa: np.ndarray, fs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The model itself as the plant: true weights from the true angle at every sample.

    Returns the descriptor state ``z`` (N, n) and the measurements ``y`` (N, p).
    """
    z = np.zeros((t.size, model.n))
    y = np.zeros((t.size, model.p))
    z_next = np.zeros(model.n)
    for k in range(t.size):
        mu = rule_weights(z_next[0])
        z[k], z1_next = model.step(mu, z_next, u[k], fa=[fa[k]], fs=[fs[k]])
        y[k] = model.output(mu, z[k], u[k], fa=[fa[k]], fs=[fs[k]])
        z_next = np.concatenate([z1_next, np.zeros(model.n - model.r)])
    return z, y


def settled(t: np.ndarray) -> np.ndarray:
    """Samples at least ``SETTLE_S`` after the start and after every fault change."""
    changes = [0.0, FA[0], FA[1], FS[0], FS[1]]
    mask = np.ones(t.size, dtype=bool)
    for c in changes:
        mask &= ~((t >= c) & (t < c + SETTLE_S))
    return mask


def main() -> int:
    model = build_model()
    failures = check_assumptions(model).failures
    print("assumptions:", "all hold" if not failures else failures)
    aug = augmented_model(model)                 # X1 = [theta, omega, fa, fs], eq. (16)
    design = synthesize(aug, method="decay", beta=0.9)
    print(f"synthesis: feasible={design.feasible}, decay={design.achieved_decay:.3f}")
    if not design.feasible:
        print("no gains:", design.reason)
        return 1

    t = np.arange(round(HORIZON_S / T)) * T
    u = (2.0 * np.sin(0.7 * t) + 1.0 * np.sin(2.3 * t))[:, None]   # (N, m)
    fa, fs = fault_signals(t)
    z, y = simulate(model, t, u, fa, fs)
    print(f"max |theta| = {np.max(np.abs(z[:, 0])):.2f} rad (sector: pi/2)")

    observer = FuzzyObserver(aug, design.gains, premise=premise)
    trajectory = observer.run(u, y)              # x1: (N, r + n_f)
    f_hat = trajectory.x1[:, aug.r:]             # the fault estimates: the last n_f entries
    f_true = np.column_stack([fa, fs])
    k = np.searchsorted(t, 10.0)                 # both faults active
    print(f"at t = {t[k]:g} s: estimates {np.round(f_hat[k], 4).tolist()}, "
          f"faults {f_true[k].tolist()} (trajectory.x1[:, {aug.r}:], {model.fault_names})")
    error = np.max(np.abs(f_hat - f_true)[settled(t)], axis=0)
    for name, e in zip(model.fault_names, error, strict=True):
        print(f"{name}: max |estimate - fault| after settling = {e:.2e}")
    # The plant is the model itself (no noise, no model error), so the error must vanish
    # up to the transient's tail: 1e-3 is 0.1 % of fa's step and 0.5 % of fs's.
    if np.any(error > TOLERANCE):
        print(f"NOT CONVERGED: an error exceeds {TOLERANCE:g}")
        return 1
    print("converged")
    return 0


if __name__ == "__main__":
    sys.exit(main())
